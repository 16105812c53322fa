"""
The results page (``docs/results.md``) and the README's results table are what ``benchmarks/results_page.py``
(``make results``) makes from the committed result files, byte for byte: a number can change only with its file,
and prose around it can change freely. The checks the generator's verdicts rest on are tested here on made-up
numbers, and each sweep's ``summary.json`` is checked to be what ``sb3-gae sweep report`` computes from its committed
``curves.csv``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
import yaml

from sb3_gae.sweeps.grid import cells
from sb3_gae.sweeps.report import summarise

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import results_learning  # noqa: E402  (benchmarks/ is not a package)
import results_page  # noqa: E402
import results_tables  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
SWEEPS = sorted(path.parent for path in RESULTS.glob("**/summary.json") if (path.parent / "curves.csv").exists())


@pytest.fixture(scope="module")
def outputs() -> dict[Path, str]:
    return results_page.outputs()


def test_the_page_and_the_readme_table_are_regenerated_byte_for_byte(outputs):
    """``make results`` leaves docs/results.md and README.md as committed (run it after changing a result file)."""
    assert set(outputs) == {ROOT / "docs" / "results.md", ROOT / "README.md", ROOT / "docs" / "gae_trpo.md"}
    for path, text in outputs.items():
        assert path.read_text(encoding="utf-8") == text, f"{path.relative_to(ROOT)} is stale: run `make results`"
    assert results_page.main(["--check"]) == 0


def test_every_readme_row_links_to_a_section_of_the_page(outputs):
    page = outputs[ROOT / "docs" / "results.md"]
    readme = outputs[ROOT / "README.md"]
    anchors = {heading.lower().replace(" ", "-") for heading in re.findall(r"^## ([A-Za-z0-9 ]+)$", page, re.M)}
    links = re.findall(r"^\| \[[^\]]+\]\(docs/results\.md#([\w-]+)\)", readme, re.M)
    assert len(links) >= 9 and set(links) <= anchors
    # the README's rows are the page's summary rows, links aside
    summary = re.findall(r"^\| \[[^\]]+\]\(#[\w-]+\) (\|.*)$", page, re.M)
    assert summary == re.findall(r"^\| \[[^\]]+\]\(docs/results\.md#[\w-]+\) (\|.*)$", readme, re.M)


def test_every_study_names_files_that_exist_and_a_command():
    current, archived = results_page.studies()
    for study in current + archived:
        assert study.commands and study.table and study.verdict and study.provenance, study.title
        for name in study.files + study.plots:
            assert (ROOT / name).exists(), (study.title, name)


@pytest.mark.parametrize("folder", SWEEPS, ids=lambda p: p.relative_to(RESULTS).as_posix())
def test_summary_is_the_report_of_the_committed_curves(folder):
    """``summary.json`` is what ``sb3-gae sweep report`` computes from the committed ``curves.csv`` (no training)."""
    grid = yaml.safe_load((ROOT / "benchmarks" / "grids" / f"{folder.name}.yml").read_text(encoding="utf-8"))
    metric = grid.get("summary_metric", "return_mean")
    again = {(r["env"], r["label"]): r for r in summarise(results_tables.runs(folder), key=metric)}
    committed = results_tables.summary(folder)
    assert again.keys() == committed.keys()
    for key, row in committed.items():
        for field, value in row.items():
            if field == "wall_s_mean":  # the run's wall time includes the work after its last curve row
                assert again[key][field] == pytest.approx(value, rel=0.02), (key, field)
            elif isinstance(value, float):
                assert again[key][field] == pytest.approx(value, rel=1e-9, abs=1e-12, nan_ok=True), (key, field)
            else:
                assert again[key][field] == value, (key, field)


def test_the_tuned_comparison_runs_on_seeds_neither_tuning_nor_ablation_used():
    settings = results_tables.grid("peers_mujoco_tuned")
    used = {cell.seed for name in ("peers_mujoco", "mujoco_ablation") for cell in cells(results_tables.grid(name))}
    assert settings["n_timesteps"] == 1_000_000 and len(settings["seeds"]) == 5 and not used & set(settings["seeds"])


def test_gait_runs_ran_their_zoo_entry_budget():
    from sb3_gae.zoo.registry import hyperparams_dir, load_hyperparams_file

    zoo = load_hyperparams_file(hyperparams_dir() / "gae_trpo.yml")
    runs = results_learning.gait_runs()
    assert {robot for robot, _ in runs} == set(results_learning.GAIT_TARGETS)
    for (robot, seed), data in runs.items():
        assert data["n_timesteps"] == float(zoo[robot]["n_timesteps"]), (robot, seed)
        assert len(data["episodes"]) == 10


def test_the_generator_keeps_the_code_s_constants():
    """The gait targets are gait_grid's, the critic's bound is GAETRPO's default ε."""
    import inspect

    import gait_grid

    from sb3_gae import GAETRPO
    from sb3_gae.common.validation import critic_options

    assert results_learning.GAIT_TARGETS == gait_grid.TARGETS
    vf_target_kl = inspect.signature(GAETRPO).parameters["vf_target_kl"].default
    assert critic_options("trust_region", vf_target_kl, None, None, None, None, None)[0] == results_learning.CRITIC_EPSILON


def test_target_verdicts():
    """The gait target column on made-up cases: met, or what is met and how many per cent short the rest is."""
    verdict = results_learning.target_verdict
    assert verdict(1000, 2.0, (800, 1.0)) == "met"
    assert verdict(640, 0.9, (800, 0.8)) == "length 20 % short, speed met"
    assert verdict(900, 0.68, (800, 0.8)) == "length met, speed 15 % short"
    assert verdict(400, 0.4, (800, 0.8)) == "length 50 % short, speed 50 % short"


def test_noise_and_pairs():
    """Paired differences and the verdict at two standard errors, on made-up finals."""
    mean, se, ahead, n = results_tables.paired({1: 10.0, 2: 12.0, 3: 14.0}, {1: 9.0, 2: 9.0, 3: 9.0, 4: 100.0})
    assert (mean, ahead, n) == (3.0, 3, 3) and se == pytest.approx(2 / 3**0.5)  # differences 1, 3, 5
    assert results_learning.noise(3.0, 1.0) == "ahead"
    assert results_learning.noise(-3.0, 1.0) == "behind"
    assert results_learning.noise(1.9, 1.0) == "level within the noise"
    assert results_learning.against(1.9, 1.0, "TRPO") == "level with TRPO within the noise"


def test_number_formats():
    assert results_tables.pm(3405.1, 64.6) == "3405 ± 65"
    assert results_tables.spaced(17945.4) == "17 945"
    assert results_tables.span([0.541, 0.739]) == "0.54–0.74" and results_tables.span([0.421, 0.424]) == "0.42"
    assert results_tables.sci(1.5e7) == "1.5e7" and results_tables.sci(3.5e7) == "3.5e7"
    assert results_tables.seeds_text([3, 4, 5, 6, 7]) == "3–7" and results_tables.seeds_text(21) == "21"
    assert results_tables.lam("lambda=0.96") == "λ = 0.96" and results_tables.lam("gae_lambda=0.98") == "gae_lambda=0.98"


def test_the_helper_table_in_the_vector_env_docs_is_the_page_s():
    """docs/vector_envs.md quotes the physics helper's A/B table: its rows are the ones the page prints."""
    study = next(s for s in results_page.studies()[0] if s.title == "The training command against the physics rate")
    docs = (ROOT / "docs" / "vector_envs.md").read_text(encoding="utf-8")
    rows = [line for line in study.extra if line.startswith("| ") and line[2:].split(" |")[0] in ("scratch", "gait model")]
    assert len(rows) == 2
    for row, label in zip(rows, ("from scratch", "from the gait model"), strict=True):
        assert row.replace(row[2:].split(" |")[0], label, 1) in docs, row
