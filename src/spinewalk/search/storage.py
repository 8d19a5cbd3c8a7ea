"""Where a study lives, and how trials of a process that died are found and retried.

``open_storage(url)``: None (in memory), any SQLAlchemy URL (``sqlite:///study.db``, embedded,
nothing to start; ``postgresql://...``, ``mysql+pymysql://...`` for several machines) or
``journal:PATH`` (Optuna's journal file, appendable from several processes or over a shared
file system).

Trials of a dead process. A driver records a heartbeat for each trial it has in flight, at once
when it asks for the trial and then every ``stale_after_s / 4`` seconds (one thread). A RUNNING
trial whose heartbeat is older than ``stale_after_s`` belongs to a process that is gone (killed,
SIGKILL included, or its machine lost): every driver, when it starts and whenever it waits,
marks such trials failed and queues a copy of each with the same parameters (WAITING), which the
next ``ask`` of any driver takes. A live driver's trials keep beating, so they are never taken.

- SQL storages: Optuna's own heartbeat (``RDBStorage(heartbeat_interval, grace_period,
  heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback)``) and
  ``fail_stale_trials``; the database marks each stale trial failed once (a row update that a
  second process cannot repeat), so a trial is retried once per death, never twice. The driver
  also writes ``spinewalk:driver`` (host:pid) on each trial as it beats it first.
- Journal files: Optuna 4-5's JournalStorage has no heartbeat, so the same scheme is kept in a
  trial system attribute (``spinewalk:heartbeat``, Unix time: the machines' clocks must agree to
  well under ``stale_after_s``); the journal's own check refuses to finish a trial twice.
- A process killed inside ``ask`` (which creates the trial, then samples its parameters: tens of
  milliseconds with TPE) leaves a RUNNING trial with no beat at all; such a trial is failed and
  retried once it started ``stale_after_s`` ago (with the parameters it had: the others are
  sampled anew).
- In memory: nothing outlives the process.

A trial is retried at most ``MAX_RETRIES`` times (a design that kills its worker every time is
given up).
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import threading
import time
import warnings
from collections.abc import Iterable, Iterator

from ..model.params import ParameterError

log = logging.getLogger(__name__)

MAX_RETRIES = 3
STALE_AFTER_S = 60  # a RUNNING trial without a heartbeat for this long is a dead process's
HEARTBEAT_ATTR = "spinewalk:heartbeat"
DRIVER_ATTR = "spinewalk:driver"  # host:pid of the driver that asked for the trial
JOURNAL_PREFIX = "journal:"
SQLITE_TIMEOUT_S = 60  # wait this long for another process's write lock instead of failing


def quiet_optuna() -> None:
    """Optuna's per-trial INFO logs and experimental-feature warnings off (the CLI reports)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed to be used")
    warnings.filterwarnings("ignore", message="PedAnovaImportanceEvaluator computes")


def describe(url: str | None) -> str:
    return "memory" if url is None else url


def open_storage(url: str | None, stale_after_s: int = STALE_AFTER_S):
    """The Optuna storage for ``url`` (see the module doc); ParameterError when it cannot be
    opened or reached."""
    import optuna

    quiet_optuna()
    if not isinstance(stale_after_s, int) or isinstance(stale_after_s, bool) or stale_after_s < 2:
        raise ParameterError(f"--stale-after needs a whole number of seconds >= 2, got "
                             f"{stale_after_s!r}")
    if url is None:
        return optuna.storages.InMemoryStorage()
    if not isinstance(url, str) or not url.strip():
        raise ParameterError("--storage needs a URL, e.g. sqlite:///study.db")
    if url.startswith(JOURNAL_PREFIX):
        from pathlib import Path

        path = Path(url[len(JOURNAL_PREFIX):])
        if not str(path) or not path.parent.is_dir():
            raise ParameterError(f"--storage {url}: the directory '{path.parent}' does not exist")
        if path.is_dir():
            raise ParameterError(f"--storage {url}: '{path}' is a directory; give a file")
        try:
            backend = optuna.storages.journal.JournalFileBackend(str(path))
            return optuna.storages.JournalStorage(backend)
        except OSError as err:
            raise ParameterError(f"cannot open --storage {url}: {err}") from None
    if "://" not in url:
        raise ParameterError(f"--storage '{url}' is not a URL: give sqlite:///FILE.db, another "
                             f"SQLAlchemy URL (postgresql://..., mysql+pymysql://...) or "
                             f"journal:FILE.log")
    from optuna.storages import RDBStorage

    kwargs = {"connect_args": {"timeout": SQLITE_TIMEOUT_S}} if url.startswith("sqlite") else {}
    try:
        import inspect

        # Optuna 4.9 renamed failed_trial_callback to heartbeat_stale_trial_callback.
        name = ("heartbeat_stale_trial_callback" if "heartbeat_stale_trial_callback" in
                inspect.signature(RDBStorage).parameters else "failed_trial_callback")
        with _sqlite_setup(url) as new_file:
            # A file made just now gets Optuna's tables at its current schema: checking that
            # schema against Optuna's migrations again loads every migration script (~40 ms
            # of a new study's CPU). Existing files (older Optuna schemas) are still checked.
            storage = RDBStorage(url, engine_kwargs=kwargs, skip_compatibility_check=new_file,
                                 heartbeat_interval=heartbeat_s(stale_after_s),
                                 grace_period=stale_after_s, **{name: retry_callback()})
        if url.startswith("sqlite"):
            _commit_without_fsync(storage.engine)
        return storage
    except ImportError as err:
        raise ParameterError(f"cannot open --storage {url}: its database driver is not "
                             f"installed ({err})") from None
    except Exception as err:  # noqa: BLE001 - SQLAlchemy's errors (unreachable, bad URL, ...)
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ParameterError(f"cannot open --storage {url}: {first}") from None


@contextlib.contextmanager
def _sqlite_setup(url: str) -> Iterator[bool]:
    """For an SQLite file: one process at a time makes Optuna's tables (two processes starting
    on a new file would both try; an flock on the file's directory; yields whether the file is
    new: absent when the lock was taken),
    and the file in write-ahead-log mode (persistent, in the file): readers no longer wait for
    writers, which makes Optuna's many small transactions several times faster with a TPE
    sampler reading the trials (docs/optimize.md). WAL needs every process on one machine (no
    network file system), as SQLite itself does for safe locking."""
    import fcntl
    import sqlite3

    from sqlalchemy.engine import make_url

    path = make_url(url).database if url.startswith("sqlite") else None
    if not path or path == ":memory:":
        yield False
        return
    # The lock is on the file's directory, never on the database file itself: closing any
    # descriptor of the database file drops every POSIX lock this process's SQLite connections
    # hold on it (SQLite's "How To Corrupt An SQLite Database File", 2.2), and two processes
    # sharing a study then corrupted it within a minute.
    folder = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    try:
        fcntl.flock(folder, fcntl.LOCK_EX)
        try:
            new = not os.path.exists(path)
            con = sqlite3.connect(path, timeout=SQLITE_TIMEOUT_S)
            try:
                con.execute("PRAGMA journal_mode=WAL")
            finally:
                con.close()
            yield new
        finally:
            fcntl.flock(folder, fcntl.LOCK_UN)
    finally:
        os.close(folder)


def _commit_without_fsync(engine) -> None:
    """Every connection of an SQLite engine with ``synchronous=NORMAL``: in WAL mode a commit
    then writes the log without waiting for the disk (fsync only at checkpoints). A commit is
    still durable when the process dies at any moment (SIGKILL included: SQLite's guarantee
    for application crashes); only a power cut may lose the last commits. Optuna commits about
    a dozen times per trial, and each fsync cost ~2.7 ms here, most of a 15 ms run."""
    from sqlalchemy import event

    def normal(dbapi_connection, _record) -> None:
        dbapi_connection.execute("PRAGMA synchronous=NORMAL")

    event.listen(engine, "connect", normal)
    engine.dispose()  # (the connections opened so far, for the tables, did not get it)


def release(storage) -> None:
    """Close an SQL storage's pooled connections (they reopen on demand): the last connection to
    an SQLite file closing checkpoints its write-ahead log into the file, so a study that has
    finished writing leaves the file whole, and a later process that only reads it (a refused
    rerun, a report) does not rewrite it."""
    engine = getattr(storage, "engine", None)
    if engine is not None:
        engine.dispose()


def retry_callback():
    """Optuna's callback that queues a copy of a failed trial (RetryHeartbeatStaleTrialCallback
    since Optuna 4.9, RetryFailedTrialCallback before)."""
    import optuna.storages as st

    cls = getattr(st, "RetryHeartbeatStaleTrialCallback", None) or st.RetryFailedTrialCallback
    return cls(max_retry=MAX_RETRIES)


def heartbeat_s(stale_after_s: int) -> int:
    return max(1, stale_after_s // 4)


def is_journal(storage) -> bool:
    import optuna

    return isinstance(storage, optuna.storages.JournalStorage)


class Heartbeat:
    """Heartbeats of this driver's trials in flight in ``study``, and the retry of dead processes'
    trials. Trials are named by their number (``trial.number``); the storage's own trial ids,
    which its heartbeat and attributes take, come from its public lookup
    (``get_trial_id_from_study_id_trial_number``), once per trial and only for a storage that
    keeps heartbeats."""

    def __init__(self, storage, study, stale_after_s: int):
        from optuna.storages import RDBStorage

        self.storage = storage
        self.study = study
        self.stale_after_s = stale_after_s
        self.mode = ("rdb" if isinstance(storage, RDBStorage) else
                     "journal" if is_journal(storage) else None)
        self.trials: dict[int, int] = {}  # number -> the storage's trial id
        self.driver = f"{socket.gethostname()}:{os.getpid()}"
        self._study_id = (None if self.mode is None else
                          storage.get_study_id_from_name(study.study_name))
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _trial_id(self, number: int) -> int:
        return self.storage.get_trial_id_from_study_id_trial_number(self._study_id, number)

    def beat(self, number: int) -> None:
        """Record who runs trial ``number`` and its first heartbeat now, and keep beating it
        until :meth:`done`."""
        if self.mode is None:
            return
        trial_id = self._trial_id(number)
        with self._lock:
            self.trials[number] = trial_id
        # The first heartbeat before the driver's name: a process killed between the two leaves
        # a trial that Optuna's stale check sees (it has a heartbeat) or that _fail_unbeaten
        # does (no name: judged by its start), never one that neither would fail, which a rerun
        # would wait for forever.
        if self._record(trial_id) and self.mode == "rdb":  # (a journal's beat says it already)
            self.storage.set_trial_system_attr(trial_id, DRIVER_ATTR, self.driver)

    def done(self, number: int) -> None:
        with self._lock:
            self.trials.pop(number, None)

    def _record(self, trial_id: int) -> bool:
        """Beat trial ``trial_id`` now; whether the beat was recorded."""
        try:
            if self.mode == "rdb":
                self.storage.record_heartbeat(trial_id)
            else:
                self.storage.set_trial_system_attr(trial_id, HEARTBEAT_ATTR, time.time())
        except Exception as err:  # noqa: BLE001 - a finished trial, a storage hiccup: beat later
            log.debug("heartbeat of trial %d not recorded: %s", trial_id, err)
            return False
        return True

    @contextlib.contextmanager
    def running(self) -> Iterator[Heartbeat]:
        """Beat the trials in flight every ``stale_after_s / 4`` seconds inside the block."""
        if self.mode is None:
            yield self
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="spinewalk-heartbeat",
                                        daemon=True)
        self._thread.start()
        try:
            yield self
        finally:
            self._stop.set()
            self._thread.join()

    def _loop(self) -> None:
        while not self._stop.wait(heartbeat_s(self.stale_after_s)):
            with self._lock:
                ids = list(self.trials.values())
            for trial_id in ids:
                self._record(trial_id)

    def fail_stale(self) -> int:
        """Fail the RUNNING trials of dead processes and queue their retries; how many."""
        import optuna
        from optuna.trial import TrialState

        study = self.study
        before = len(study.get_trials(deepcopy=False, states=(TrialState.WAITING,)))
        if self.mode == "rdb":
            optuna.storages.fail_stale_trials(study)
        if self.mode is not None:
            self._fail_unbeaten()
        return len(study.get_trials(deepcopy=False, states=(TrialState.WAITING,))) - before

    def _fail_unbeaten(self) -> None:
        """Fail and retry the RUNNING trials without a fresh beat: a journal's trials whose
        heartbeat attribute is older than ``stale_after_s``, and (any storage) trials that never
        got their first beat, their process killed between creating the trial in ``ask``
        (which samples its parameters) and the beat that follows, ``stale_after_s`` ago."""
        from optuna.exceptions import UpdateFinishedTrialError
        from optuna.trial import TrialState

        now = time.time()
        with self._lock:
            mine = set(self.trials)
        retry = retry_callback()
        mark = HEARTBEAT_ATTR if self.mode == "journal" else DRIVER_ATTR
        for t in self.study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            if t.number in mine:
                continue
            beat = t.system_attrs.get(mark)
            if beat is None:
                start = t.datetime_start.timestamp() if t.datetime_start else now
                if now - start < self.stale_after_s:
                    continue
            elif self.mode == "rdb" or now - float(beat) < self.stale_after_s:
                continue  # (a beaten SQL trial is Optuna's fail_stale_trials' to judge)
            trial_id = self._trial_id(t.number)
            try:
                if not self.storage.set_trial_state_values(trial_id, TrialState.FAIL):
                    continue
            except UpdateFinishedTrialError:
                continue  # another driver failed it first
            retry(self.study, self.storage.get_trial(trial_id))

    def fail_now(self, trials: Iterable) -> None:
        """This driver stops (Ctrl-C, an error): fail its trials in flight and queue their
        retries now, without waiting for them to go stale."""
        from optuna.trial import TrialState

        retry = retry_callback()
        for trial in trials:
            self.done(trial.number)
            try:
                failed = self.study.tell(trial, state=TrialState.FAIL)
            except Exception:  # noqa: BLE001 - finished meanwhile, or the storage is gone
                continue
            retry(self.study, failed)


__all__ = ["DRIVER_ATTR", "HEARTBEAT_ATTR", "JOURNAL_PREFIX", "MAX_RETRIES", "STALE_AFTER_S", "Heartbeat",
           "describe", "heartbeat_s", "is_journal", "open_storage", "quiet_optuna", "release"]
