"""benchmarks/tuning.py: the summary of an -optimize study read back from its journal, and stale trials released."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import optuna
import pytest
from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution
from optuna.trial import TrialState, create_trial

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from tuning import load_study, main

DISTRIBUTIONS = {
    "gae_lambda": CategoricalDistribution((0.9, 0.98, 1.0)),
    "target_kl": FloatDistribution(1e-3, 0.1, log=True),
    "n_steps_pow": IntDistribution(8, 13),
    "net_arch": CategoricalDistribution(("paper", "small")),
    "activation_fn": CategoricalDistribution(("relu", "tanh")),
}


def params(lam: float, kl: float, pow_: int, net: str, act: str) -> dict:
    return {"gae_lambda": lam, "target_kl": kl, "n_steps_pow": pow_, "net_arch": net, "activation_fn": act}


@pytest.fixture
def journal(tmp_path: Path) -> Path:
    path = tmp_path / "study.log"
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(path)))
    study = optuna.create_study(storage=storage, study_name="s", direction="maximize")
    study.set_user_attr("command", "sb3-gae train -optimize ...")
    values = [(1200.0, params(0.98, 0.02, 10, "paper", "relu")), (3100.0, params(1.0, 0.05, 11, "small", "tanh")),
              (900.0, params(0.9, 0.003, 9, "paper", "tanh"))]  # fmt: skip
    for value, p in values:
        study.add_trial(create_trial(value=value, params=p, distributions=DISTRIBUTIONS))
    study.add_trial(create_trial(state=TrialState.PRUNED, params=params(0.9, 0.09, 8, "small", "relu"),
                                 distributions=DISTRIBUTIONS, intermediate_values={0: 10.0, 1: 12.0}))  # fmt: skip
    study.add_trial(create_trial(state=TrialState.RUNNING, params=params(1.0, 0.01, 12, "paper", "relu"),
                                 distributions=DISTRIBUTIONS))  # fmt: skip
    return path


def test_summary_names_the_best_complete_trial_and_its_gae_trpo_keywords(journal: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["summary", str(journal), "--study", "s", "--out", str(out)]) == 0
    best = json.loads((out / "best.json").read_text())
    assert (best["number"], best["value"]) == (1, 3100.0)  # the highest complete value, not the running one
    assert best["trials"]["COMPLETE"] == 3 and best["trials"]["PRUNED"] == 1 and best["trials"]["RUNNING"] == 1
    kwargs = best["gae_trpo_kwargs"]  # the zoo's converter: 2**11 steps, the "small" net, tanh by name
    assert kwargs["n_steps"] == 2048 and kwargs["gae_lambda"] == 1.0 and kwargs["target_kl"] == 0.05
    assert kwargs["policy_kwargs"] == {"net_arch": {"pi": [64, 64], "vf": [64, 64]}, "activation_fn": "Tanh"}
    with open(out / "trials.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [row["state"] for row in rows] == ["COMPLETE", "COMPLETE", "COMPLETE", "PRUNED", "RUNNING"]
    assert rows[3]["last_step"] == "1"
    table = [line for line in (out / "summary.md").read_text().splitlines() if line.startswith("| ")]
    assert [line.split(" | ")[1] for line in table[1:]] == ["1", "0", "2"]  # ranked by value: trials 1, 0, 2


def test_release_marks_running_trials_failed_and_nothing_else(journal: Path) -> None:
    assert main(["release", str(journal), "--study", "s"]) == 0
    states = [trial.state for trial in load_study(str(journal), "s").trials]
    assert states == [TrialState.COMPLETE] * 3 + [TrialState.PRUNED, TrialState.FAIL]


def test_missing_journal_or_study_is_a_clear_error(journal: Path, tmp_path: Path, capsys) -> None:
    assert main(["summary", str(tmp_path / "none.log"), "--study", "s", "--out", str(tmp_path)]) == 2
    assert main(["release", str(journal), "--study", "other"]) == 2
    assert "no journal file" in capsys.readouterr().err
