"""spinewalk optimize's storage: resume after SIGKILL, two processes on one study, and bad input
that never touches a database (docs/optimize.md)."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from spinewalk.cli import app

SHORT = ["--set", "t_end=6", "--param", "alpha=100:170", "--param", "kappa=0.2:0.9"]
LONG = ["--set", "t_end=60", "--param", "alpha=100:170", "--param", "kappa=0.2:0.9"]  # ~20 ms


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "spinewalk.cli", "optimize", *args]


def trials(db: Path) -> list[tuple]:
    """(number, state, params json) of every trial, read with plain sqlite3."""
    con = sqlite3.connect(db)
    try:
        rows = con.execute("SELECT trial_id, number, state FROM trials ORDER BY number").fetchall()
        params = con.execute("SELECT trial_id, param_name, param_value FROM trial_params"
                             ).fetchall()
        values = dict(con.execute("SELECT trial_id, value FROM trial_values").fetchall())
    finally:
        con.close()
    by_id: dict[int, dict] = {}
    for tid, name, value in params:
        by_id.setdefault(tid, {})[name] = value
    return [(n, state, json.dumps(by_id.get(tid, {}), sort_keys=True), values.get(tid))
            for tid, n, state in rows]


def retries_of(db: Path) -> dict[int, list[int]]:
    """Original trial number -> numbers of its retries (Optuna's 'failed_trial' attribute)."""
    con = sqlite3.connect(db)
    try:
        rows = con.execute("SELECT t.number, a.value_json FROM trial_system_attributes a JOIN "
                           "trials t ON a.trial_id = t.trial_id WHERE a.key = 'failed_trial'"
                           ).fetchall()
    finally:
        con.close()
    out: dict[int, list[int]] = {}
    for number, value in rows:
        out.setdefault(json.loads(value), []).append(number)
    return out


def complete_count(db: Path, state: str = "COMPLETE") -> int:
    try:
        return sum(t[1] == state for t in trials(db))
    except sqlite3.Error:
        return 0


def running_count(db: Path) -> int:
    return complete_count(db, "RUNNING")


def test_resume_after_sigkill_keeps_every_trial_and_finishes(tmp_path):
    """A study killed with SIGKILL mid-run keeps every completed trial (same parameters, same
    values); rerunning the command fails its dead RUNNING trials, retries each once with the
    same parameters, and ends with exactly the requested number complete, none RUNNING."""
    db = tmp_path / "study.db"
    args = cli(*LONG, "--trials", "80", "--workers", "2", "--stale-after", "2", "--seed", "1",
               "--storage", f"sqlite:///{db}", "--no-progress", "--json")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.monotonic() + 240
    # Killed with trials in flight: a seeded study on two workers runs in rounds, and between
    # two rounds none is running.
    while not (complete_count(db) >= 8 and running_count(db) > 0) and proc.poll() is None \
            and time.monotonic() < deadline:
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = trials(db)
    done_before = [t for t in before if t[1] == "COMPLETE"]
    running = [t for t in before if t[1] == "RUNNING"]
    assert 8 <= len(done_before) < 80, "the kill came too late to test anything"
    assert running, "no trial was in flight when killed"

    out = subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    after = trials(db)
    by_number = {t[0]: t for t in after}
    for t in done_before:  # every completed trial kept, unchanged
        assert by_number[t[0]] == t
    assert sum(t[1] == "COMPLETE" for t in after) == 80
    assert not [t for t in after if t[1] in ("RUNNING", "WAITING")]
    retried = retries_of(db)
    for t in running:  # failed, and its design retried exactly once, to completion (a trial
        # killed while its parameters were being sampled is retried with those it had)
        assert by_number[t[0]][1] == "FAIL"
        copies = [by_number[n] for n in retried.get(t[0], [])]
        assert len(copies) == 1 and copies[0][1] == "COMPLETE"
        assert json.loads(t[2]).items() <= json.loads(copies[0][2]).items()
    assert json.loads(out.stdout)["n_trials"] == 80


def test_two_processes_share_one_study(tmp_path):
    """Two optimize processes started together on one SQLite study both do trials, none twice,
    and the study ends with the requested count (one more per process at most: near the end
    each reads the count at every ask, and both may ask at the same moment)."""
    db = tmp_path / "study.db"
    args = cli(*SHORT, "--trials", "40", "--workers", "1", "--storage", f"sqlite:///{db}",
               "--no-progress", "--json")
    procs = [subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    reports = [json.loads(o[0]) for o in outs]
    assert all(r["n_new"] > 0 for r in reports)
    done = [t for t in trials(db) if t[1] == "COMPLETE"]
    assert 40 <= len(done) <= 42 and sum(r["n_new"] for r in reports) == len(done)
    assert len({t[2] for t in done}) == len(done)  # no design evaluated twice


# ---- bad input: one line, exit 2, no database touched --------------------------------------------


def refuse(args: list[str], *words: str) -> str:
    result = CliRunner().invoke(app, ["optimize", *args])
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), lines
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("args, words", [
    (["--param", "alpah=90:175"], ["unknown parameter 'alpah'", "alpha"]),
    (["--param", "alpha=90:175", "--objective", "sped_mps:max"], ["unknown objective",
                                                                   "speed_mps"]),
    (["--param", "alpha=120:120"], ["empty range"]),
    (["--param", "alpha=175:90"], ["inverted range"]),
    (["--param", "cable=linear,slack"], ["cable = 'slack'", "cannot run"]),
    (["--param", "alpha=90:175", "--constraint", "flying"], ["unknown constraint"]),
    (["--param", "alpha=90:175", "--sampler", "bayes"], ["unknown sampler"]),
    (["--param", "alpha=90:175", "--set", "kapa=0.5"], ["kapa"]),
])
def test_bad_search_never_creates_the_database(tmp_path, args, words):
    """Bad input is refused in one line (exit 2) before the storage is opened: no file made."""
    db = tmp_path / "new.db"
    refuse([*args, "--storage", f"sqlite:///{db}"], *words)
    assert not db.exists()


@pytest.mark.parametrize("args, words", [
    (["--param", "alpha=90:175", "--param", "kappa=0.2:0.9"], ["exists with another search",
                                                               "space"]),
    (["--param", "alpha=100:170", "--objective", "step_period_s:min"], ["objectives"]),
    (["--param", "alpha=100:170", "--set", "k=200"], ["base"]),
    (["--param", "alpha=100:170", "--param", "kappa=0.2:0.9:log"], ["space"]),
])
def test_other_search_on_an_existing_study_changes_nothing(tmp_path, args, words):
    """Rerunning an existing study with another space, objectives or fixed parameters is
    refused (exit 2) and leaves the database file byte for byte as it was."""
    db = tmp_path / "study.db"
    url = f"sqlite:///{db}"
    ok = CliRunner().invoke(app, ["optimize", "--param", "alpha=100:170", "--set", "t_end=2",
                                  "--trials", "3", "--workers", "1", "--storage", url])
    assert ok.exit_code == 0, ok.output
    before = digest(db)
    refuse([*args, "--set", "t_end=2", "--storage", url] if "--set" not in args else
           [*args, "--storage", url], *words)
    assert digest(db) == before


@pytest.mark.parametrize("url, words", [
    ("sqlite:///{tmp}/nodir/x.db", ["cannot open --storage"]),
    ("postgresql://nobody@127.0.0.1:1/none", ["cannot open --storage"]),
    ("journal:{tmp}/nodir/x.log", ["does not exist"]),
    ("study.db", ["not a URL"]),
])
def test_unreachable_storage_is_one_line(tmp_path, url, words):
    """A storage that cannot be opened or reached is one line naming it, exit 2."""
    refuse(["--param", "alpha=100:170", "--storage", url.format(tmp=tmp_path)], *words)


def test_resume_from_the_record_and_json(tmp_path):
    """--storage alone continues the recorded study up to --trials; --json has best, n_trials,
    study and storage; a journal file works the same way."""
    for url in (f"sqlite:///{tmp_path / 's.db'}", f"journal:{tmp_path / 's.log'}"):
        first = CliRunner().invoke(app, ["optimize", "--param", "alpha=140:160", "--set",
                                         "t_end=8", "--trials", "3", "--workers", "1",
                                         "--storage", url, "--json"])
        assert first.exit_code == 0, first.output
        again = CliRunner().invoke(app, ["optimize", "--trials", "5", "--workers", "1",
                                         "--storage", url, "--json"])
        assert again.exit_code == 0, again.output
        report = json.loads(again.stdout)
        assert report["n_trials"] == 5 and report["n_new"] == 2
        assert report["study"] == "spinewalk" and report["storage"] == url
        assert len(report["best"]) == 1 and set(report["best"][0]) >= {"params", "values"}
        assert report["space"] == ["alpha=140:160"] and report["base"] == {"t_end": 8}


def test_report_option_and_study_report(tmp_path):
    """--report DIR writes report.md with the re-simulated best (identical to the stored value);
    `spinewalk study report` writes the same from the storage alone; an unknown study is one
    line, exit 2."""
    url = f"sqlite:///{tmp_path / 's.db'}"
    args = ["optimize", "--param", "alpha=145:160", "--set", "t_end=8", "--set",
            "output_rate=20", "--trials", "4", "--workers", "1", "--seed", "0", "--storage", url]
    first = CliRunner().invoke(app, [*args, "--report", str(tmp_path / "r1"), "--json"])
    assert first.exit_code == 0, first.output
    assert (tmp_path / "r1" / "report.md").exists()
    again = CliRunner().invoke(app, ["study", "report", "--storage", url, "--out",
                                     str(tmp_path / "r2"), "--json"])
    assert again.exit_code == 0, again.output
    rep = json.loads(again.stdout)
    assert rep["reproduced"] is True
    assert json.loads((tmp_path / "r2" / "best.json").read_text())[0]["identical"]
    bad = CliRunner().invoke(app, ["study", "report", "--storage", url, "--study", "nope",
                                   "--out", str(tmp_path / "r3")])
    assert bad.exit_code == 2 and "no study 'nope'" in bad.stderr


def test_cmaes_refuses_two_objectives(tmp_path):
    """CMA-ES optimises one objective: asking it for two is refused before any storage."""
    db = tmp_path / "x.db"
    refuse(["--param", "alpha=100:170", "--objective", "speed_mps:max", "--objective",
            "spectral_radius:min", "--sampler", "cmaes", "--storage", f"sqlite:///{db}"],
           "cmaes")
    assert not db.exists()


def test_ctrl_c_fails_and_requeues_the_trials_in_flight(tmp_path):
    """Ctrl-C (SIGINT) stops the study with exit code 130 and one line; its trials in flight
    are failed and queued again at once (none left RUNNING), and a rerun finishes the count."""
    db = tmp_path / "study.db"
    args = cli(*LONG, "--trials", "80", "--workers", "2", "--storage", f"sqlite:///{db}",
               "--no-progress", "--json")
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while complete_count(db) < 5 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    states = [t[1] for t in trials(db)]
    assert "RUNNING" not in states
    assert states.count("WAITING") == states.count("FAIL")  # each failed one queued again
    out = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert sum(t[1] == "COMPLETE" for t in trials(db)) == 80


def test_sqlite_commits_do_not_wait_for_the_disk_but_survive_the_process(tmp_path):
    """Every connection of a study's SQLite engine runs in WAL mode with synchronous=NORMAL
    (SQLite's codes: journal_mode 'wal', synchronous 1): a commit does not wait for fsync (the
    cost of most of a trial before), and a row committed by a process that is then SIGKILLed is
    still there (SQLite's guarantee for application crashes, checked here on its own)."""
    from spinewalk.search.storage import open_storage

    db = tmp_path / "s.db"
    storage = open_storage(f"sqlite:///{db}", 60)
    with storage.engine.connect() as con:
        assert con.exec_driver_sql("PRAGMA synchronous").scalar() == 1
        assert con.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
    code = ("import os, signal, sqlite3, sys\n"
            "con = sqlite3.connect(sys.argv[1])\n"
            "con.execute('PRAGMA synchronous=NORMAL')\n"
            "con.execute('CREATE TABLE t (x)')\n"
            "con.execute('INSERT INTO t VALUES (42)')\n"
            "con.commit()\n"
            "os.kill(os.getpid(), signal.SIGKILL)\n")
    killed = tmp_path / "k.db"
    sqlite3.connect(killed).execute("PRAGMA journal_mode=WAL").close()
    proc = subprocess.run([sys.executable, "-c", code, str(killed)])
    assert proc.returncode == -signal.SIGKILL
    assert sqlite3.connect(killed).execute("SELECT x FROM t").fetchall() == [(42,)]


def test_opening_a_study_never_opens_the_database_file_itself(tmp_path, monkeypatch):
    """The setup lock of a new SQLite study is taken on the file's directory. Closing any
    descriptor of the database file would drop every POSIX lock this process's SQLite
    connections hold on it (SQLite's "How To Corrupt An SQLite Database File", 2.2): with the
    lock on the file itself, two processes sharing a study corrupted it ("database disk image
    is malformed") within 90 s. Checked here: nothing in Python opens the .db path."""
    import builtins

    from spinewalk.search.storage import open_storage

    db = tmp_path / "s.db"
    opened = []
    real_open, real_os_open = builtins.open, os.open
    monkeypatch.setattr(builtins, "open", lambda f, *a, **k: (opened.append(str(f)),
                                                               real_open(f, *a, **k))[1])
    monkeypatch.setattr(os, "open", lambda f, *a, **k: (opened.append(str(f)),
                                                        real_os_open(f, *a, **k))[1])
    open_storage(f"sqlite:///{db}", 60)
    assert str(db) not in opened and str(tmp_path) in opened  # (the directory's lock)
    assert sqlite3.connect(db).execute("PRAGMA integrity_check").fetchone() == ("ok",)
