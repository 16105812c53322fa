"""
Who runs which cell: claims kept in an Optuna storage (a journal file or an RDB such as PostgreSQL), so that
any worker may be killed at any moment and any number started or restarted at any time, and every cell of the
grid is still finished exactly once.

An *attempt* at a cell is an Optuna study named ``<sweep>/<cell id>#<k>``. Creating a study with a given name
succeeds for exactly one process (the storage's own uniqueness: a unique column in an RDB, the replayed log of
a journal), so a worker owns a cell when it created its next attempt. The attempt's user attributes hold its
state (``running``, ``done``, ``failed`` with the error), the worker's host and pid, and a heartbeat counter.
An attempt whose worker is gone (a dead pid on this host, or a heartbeat that has not moved for ``stale_s``
seconds, as seen by the observer's own clock) is stale: the next worker creates attempt ``k + 1`` and continues
the cell from its last checkpoint. Cells added to the grid have no attempt yet, so they are simply run.

Why these claims are written here rather than taken from Optuna's heartbeat and stale-trial retry
(``RDBStorage(heartbeat_interval=..., grace_period=..., heartbeat_stale_trial_callback=...)`` with
``RetryHeartbeatStaleTrialCallback`` and ``optuna.storages.fail_stale_trials``), as ``tests/test_sweep_store.py``
shows:

- Optuna's heartbeat exists only for an RDB: its ``JournalStorage`` (Optuna 5.1) is no ``BaseHeartbeat``, and
  ``fail_stale_trials`` does nothing on it. A sweep on one machine keeps its claims in a journal file
  (``OUT/.sweep.journal``, where workers can be added with ``--storage journal:...``), so the journal needs a
  heartbeat of its own anyway, and one mechanism serves both kinds of storage.
- Optuna fails a trial only once its heartbeat is older than the grace period. A worker on this host that was
  killed is seen dead at once here (its pid, checked with its start time), so its cell is taken over without
  waiting.
- The claims of sweeps already under way are these studies, in their storages: the next ``sb3-gae sweep run``
  resumes them as they are.
"""

from __future__ import annotations

import os
import platform
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HOST = platform.node()


def _pid_start(pid: int) -> str | None:
    """Start time of a process (Linux ``/proc``), so that a reused pid is not taken for the old process."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]


def pid_alive(pid: int, start: str | None) -> bool:
    if Path("/proc").is_dir():
        now = _pid_start(pid)
        return now is not None and (start is None or now == start)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def open_storage(url: str, retries: int = 20) -> Any:
    """
    An Optuna storage from ``journal:PATH`` or an RDB URL. Several workers creating an RDB's tables at the same
    moment can collide (SQLite: ``table studies already exists``): the start is retried.
    """
    import optuna
    import optuna.storages.journal
    import sqlalchemy.exc

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if url.startswith("journal:"):
        backend = optuna.storages.journal.JournalFileBackend(url[len("journal:") :])
        return optuna.storages.JournalStorage(backend)
    engine_kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    for attempt in range(retries):
        try:
            return optuna.storages.RDBStorage(url, engine_kwargs=engine_kwargs)
        except (sqlalchemy.exc.OperationalError, sqlalchemy.exc.IntegrityError, sqlalchemy.exc.ProgrammingError) as e:
            if attempt == retries - 1:
                raise RuntimeError(
                    f"could not open {url} ({e.__class__.__name__}: {str(e).splitlines()[0]}); for concurrent workers "
                    "on one machine prefer a journal file: --storage journal:PATH"
                ) from e
            time.sleep(0.2 + 0.1 * attempt)
    raise AssertionError("unreachable")


@dataclass
class Attempt:
    cell_id: str
    k: int
    study_id: int
    attrs: dict[str, Any]

    @property
    def state(self) -> str:
        return str(self.attrs.get("state", "claiming"))


class CellStore:
    """
    The claims of one sweep in one storage.

    :param url: ``journal:PATH`` or an RDB URL
    :param sweep: the sweep's name (prefix of its studies)
    :param heartbeat_s: seconds between heartbeats of a running attempt
    :param stale_s: seconds without a heartbeat after which another host's attempt is taken over
    """

    def __init__(self, url: str, sweep: str, heartbeat_s: float = 10.0, stale_s: float = 120.0) -> None:
        self.storage = open_storage(url)
        self.prefix = f"{sweep}/"
        self.heartbeat_s = heartbeat_s
        self.stale_s = stale_s
        self._seen: dict[int, tuple[Any, float]] = {}

    def latest(self) -> dict[str, Attempt]:
        """:return: the latest attempt of every cell that has one"""
        found: dict[str, Attempt] = {}
        for study in self.storage.get_all_studies():
            name = study.study_name
            if not name.startswith(self.prefix) or "#" not in name:
                continue
            cell_id, _, k = name[len(self.prefix) :].rpartition("#")
            attempt = Attempt(cell_id, int(k), study._study_id, dict(study.user_attrs))
            if cell_id not in found or attempt.k > found[cell_id].k:
                found[cell_id] = attempt
        return found

    def stale(self, attempt: Attempt) -> bool:
        """Whether the attempt's worker is gone: a dead pid on this host, or a heartbeat stopped for ``stale_s``."""
        # by hand, not optuna.storages.fail_stale_trials: a journal has no Optuna heartbeat, and a dead pid on this
        # host is seen at once rather than after a grace period (see the module's docstring)
        attrs = attempt.attrs
        if attrs.get("host") == HOST and "pid" in attrs:
            return not pid_alive(int(attrs["pid"]), attrs.get("pid_start"))
        beat = attrs.get("beat")
        seen_beat, since = self._seen.get(attempt.study_id, (None, time.monotonic()))
        if seen_beat != beat or attempt.study_id not in self._seen:
            self._seen[attempt.study_id] = (beat, time.monotonic())
            return False
        return time.monotonic() - since > self.stale_s

    def claim(self, cell_id: str, k: int) -> int | None:
        """Create attempt ``k`` of a cell; :return: its study id, or None when another worker created it first."""
        import optuna

        try:
            study_id = self.storage.create_new_study([optuna.study.StudyDirection.MINIMIZE], f"{self.prefix}{cell_id}#{k}")
        except optuna.exceptions.DuplicatedStudyError:
            return None
        self.set(study_id, host=HOST, pid=os.getpid(), pid_start=_pid_start(os.getpid()), beat=0, t=time.time())
        self.set(study_id, state="running")
        return study_id

    def set(self, study_id: int, **attrs: Any) -> None:
        for key, value in attrs.items():
            self.storage.set_study_user_attr(study_id, key, value)

    def heartbeat(self, study_id: int) -> Callable[[], None]:
        """Beat for the attempt from a thread until the returned function is called."""
        stop = threading.Event()

        def beat() -> None:
            n = 0
            while not stop.wait(self.heartbeat_s):
                n += 1
                try:
                    self.set(study_id, beat=n)
                except Exception as e:  # a storage hiccup must not kill the cell; the next beat tries again
                    print(f"heartbeat failed: {e}", file=sys.stderr)

        thread = threading.Thread(target=beat, daemon=True)
        thread.start()

        def end() -> None:
            stop.set()
            thread.join()

        return end
