"""
The update-cost study of the results page (``benchmarks/results_update.py``): its verdicts recomputed here from the
committed files by hand.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import results_update  # noqa: E402  (benchmarks/ is not a package)

RESULTS = ROOT / "benchmarks" / "results"


def test_the_free_update_bound_is_one_over_the_rest_of_the_profile():
    """A free update leaves everything but the policy and value steps: the bound is 1 / (1 - their share), with
    the shares of the committed Hopper-v5 profile summed here by category name."""
    profile = json.loads((RESULTS / "profiles" / "update_hopper_v5" / "double_backward.json").read_text())
    update = sum(v for k, v in profile["shares"].items() if k.startswith(("policy_", "critic_")) or k == "update_other")
    study = results_update.update_cost_study()
    hopper = next(line for line in study.verdict if line.startswith("- Hopper-v5"))
    assert f"at most {1 / (1 - update):.2f}×" in hopper
    assert f"the update is {100 * update:.0f} %" in hopper


def test_the_compile_bound_is_the_savings_less_the_compile_time():
    data = json.loads((RESULTS / "speed" / "update_compile_hopper_v5.json").read_text())
    profile = json.loads((RESULTS / "profiles" / "update_hopper_v5" / "double_backward.json").read_text())
    scale = data["projection"]["steps"] / (profile["steps_per_s"] * profile["wall_s"])
    calls = {"fisher": "policy_cg_fisher_products", "gauss_newton": "critic_gauss_newton_products"}
    calls["rollout_forward"] = "rollout_policy_forward"
    saved = sum(
        profile["calls"][calls[k]] * scale * (p["eager_ms"] - p["compiled_ms"]) / 1e3 for k, p in data["pieces"].items()
    )
    compile_s = sum(p["compile_s"] for p in data["pieces"].values())
    wall = profile["wall_s"] * scale
    assert data["projection"]["ratio"] == pytest.approx(wall / (wall - saved + compile_s))
    for piece in data["pieces"].values():
        if piece["relative_difference"] is not None:
            assert piece["relative_difference"] < 1e-4  # the compiled product is the same product
