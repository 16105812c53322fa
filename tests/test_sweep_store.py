"""
Why the sweep keeps its own claims (``sb3_gae/sweeps/store.py``) rather than Optuna's heartbeat and failed-trial
retry: what Optuna does with the trial of a killed worker, on the two kinds of storage a sweep uses, against what
the sweep's contract needs (a killed worker's cell is taken over; on this host at once).
"""

from __future__ import annotations

import subprocess
import sys

import optuna
import pytest
from optuna.storages import JournalStorage, RDBStorage, fail_stale_trials
from optuna.storages.journal import JournalFileBackend
from optuna.trial import TrialState

from sb3_gae.sweeps.store import CellStore, pid_alive

pytestmark = pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")  # the heartbeat API


def dead_pid() -> int:
    """The pid of a process of this host that has exited."""
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(proc.stdout)
    assert not pid_alive(pid, None)
    return pid


def claimed_by_a_dead_worker(url: str) -> bool:
    """Whether the sweep's store, on ``url``, sees a claim whose worker (on this host) has exited as stale."""
    store = CellStore(url, "s", stale_s=3600.0)
    study_id = store.claim("cell", 0)
    assert study_id is not None
    store.set(study_id, pid=dead_pid())
    return store.stale(store.latest()["cell"])


def test_journal_storage_has_no_heartbeat(tmp_path):
    """A journal (a local sweep's ``OUT/.sweep.journal``) has no Optuna heartbeat: a killed worker's trial stays
    RUNNING for ever, while the sweep's claim of a dead worker is taken over at once."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = JournalStorage(JournalFileBackend(str(tmp_path / "optuna.journal")))
    assert not isinstance(storage, optuna.storages._heartbeat.BaseHeartbeat)
    study = optuna.create_study(storage=storage)
    study.ask()  # a worker's trial; the worker is then killed
    fail_stale_trials(study)
    assert [t.state for t in study.get_trials()] == [TrialState.RUNNING]  # never failed, never retried
    assert claimed_by_a_dead_worker(f"journal:{tmp_path / 'sweep.journal'}")


def test_rdb_heartbeat_waits_for_its_grace_period(tmp_path):
    """On an RDB, Optuna fails (and retries) a killed worker's trial only after the grace period; the sweep sees a
    dead pid on this host at once, on the same storage."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    url = f"sqlite:///{tmp_path / 'optuna.db'}"
    if hasattr(optuna.storages, "RetryHeartbeatStaleTrialCallback"):  # Optuna >= 4.9 (the older names are deprecated)
        retry = {"heartbeat_stale_trial_callback": optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=1)}
    else:
        retry = {"failed_trial_callback": optuna.storages.RetryFailedTrialCallback(max_retry=1)}
    storage = RDBStorage(url, heartbeat_interval=1, grace_period=60, **retry)
    study = optuna.create_study(storage=storage)
    trial = study.ask()
    storage.record_heartbeat(trial._trial_id)  # the worker beat once, then was killed
    fail_stale_trials(study)
    assert [t.state for t in study.get_trials()] == [TrialState.RUNNING]  # still its, for up to a minute
    assert claimed_by_a_dead_worker(f"sqlite:///{tmp_path / 'sweep.db'}")
