"""benchmarks/gait_report.py's gait statistics, on made-up contacts, angles and roll with known answers."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest
from sweep_helpers import ROOT

import gae_envs  # noqa: F401

sys.path.insert(0, str(ROOT / "benchmarks"))  # the benchmark scripts are not a package
from gait_report import gait_stats


def test_gait_stats_known_answers():
    model = gym.make("GaeTARS-v0").unwrapped.model  # type: ignore[attr-defined]
    # 4 steps, 4 blocks in the layout's order: outer left, inner left, inner right, outer right
    touching = np.array([[1, 0, 0, 0], [0, 0, 0, 0], [1, 1, 0, 0], [0, 0, 0, 0]], dtype=bool)
    angles = np.zeros((4, model.njnt - 1))
    angles[:, 1] = np.radians([10.0, -10.0, 10.0, -10.0])  # inner left swings with a std of exactly 10°
    rolls = np.sin(np.radians([5.0, -5.0, 15.0, -15.0]))  # |lean| 5, 5, 15, 15: mean 10°
    stats = gait_stats(model, touching, angles, rolls)
    assert list(stats["contact_fraction"]) == [
        "block_outer_left",
        "block_inner_left",
        "block_inner_right",
        "block_outer_right",
    ]
    assert list(stats["contact_fraction"].values()) == [0.5, 0.25, 0.0, 0.0]
    assert stats["flight_fraction"] == 0.5  # steps 2 and 4: no block on the floor
    assert stats["hinge_swing_deg"]["hinge_inner_left"] == pytest.approx(10.0)
    assert stats["hinge_swing_deg"]["hinge_outer_left"] == 0.0
    assert stats["roll_deg"] == pytest.approx(10.0)
