"""
The Python line's studies of the results page (``benchmarks/results_python_line.py``): the verdicts recomputed from
the committed files, the ablation's table on made-up evaluations, and the paragraph beside the snippet.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import results_page  # noqa: E402  (benchmarks/ is not a package)
import results_python_line  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"


def test_the_python_line_paragraph_counts_the_seeds_that_met_the_target():
    runs = [json.loads(path.read_text()) for path in sorted((RESULTS / "python_line").glob("*_seed*.json"))]
    snippet = [r for r in runs if r["kind"] == "snippet"]
    for run in runs:  # the verdict of each run, from its episodes
        length = sum(e["length"] for e in run["episodes"]) / len(run["episodes"])
        speed = sum(e["forward_speed"] for e in run["episodes"]) / len(run["episodes"])
        assert run["meets_target"] == (length >= 800 and speed >= 1.0)
    met = sum(r["meets_target"] for r in snippet)
    lines = results_python_line.python_line_text()
    assert f"met on {met} of {len(snippet)} seeds" in " ".join(lines)
    text = "\n".join(lines)
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    page = (ROOT / "docs" / "gae_trpo.md").read_text(encoding="utf-8")
    for document in (readme, page):
        assert f"{results_page.LINE_BEGIN}\n{text}\n{results_page.LINE_END}" in document


def test_a_document_without_its_markers_is_refused():
    with pytest.raises(ValueError, match="expected one"):
        results_page.spliced("no markers here", results_page.LINE_BEGIN, results_page.LINE_END, ["x"])
    twice = f"{results_page.LINE_BEGIN}\n{results_page.LINE_END}\n" * 2
    with pytest.raises(ValueError, match="expected one"):
        results_page.spliced(twice, results_page.LINE_BEGIN, results_page.LINE_END, ["x"])


def test_the_ablation_table_marks_the_target_and_the_runs_not_made():
    settings = {"seeds": [0, 1], "variants": [{"label": "1 defaults"}, {"label": "2 more", "seeds": [0]}]}
    evals = {
        ("1 defaults", 0): {"mean": {"length": 1000.0, "forward_speed": 0.99}},  # just under the speed
        ("2 more", 0): {"mean": {"length": 800.0, "forward_speed": 1.0}},  # both at the target: met
    }
    rows = results_python_line._ablation_rows(settings, evals)
    assert rows == [
        ["1 defaults", "0", "1000", "0.99", "missed"],
        ["1 defaults", "1", "–", "–", "not finished yet"],
        ["2 more", "0", "800", "1.00", "met"],
    ]
