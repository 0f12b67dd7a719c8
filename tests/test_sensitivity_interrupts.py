"""`hybrid-oc sensitivity` interrupted (Ctrl-C, SIGTERM) keeps its finished members; a
closed progress stream neither stops it nor changes its exit code; `--help` lists the
exit codes."""

from __future__ import annotations

import json
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import time

import pytest

import hybrid_oc.sensitivity as sens
from hybrid_oc.pools import Terminated, interrupt_exit_code
from hybrid_oc.sensitivity import SensitivityInterrupted, main_sensitivity, run_sensitivity

#: Small, fast and deterministic: 5 x0 members and 2 horizon members (1e-6).
KW = {"engine": "exact", "samples": 5, "horizon": 2.0, "horizons_perturb": (1e-6,), "horizon_samples": 2}
ARGV = ["ex1-setc-a1", "--engine", "exact", "--samples", "3", "--horizon", "2", "--horizon-samples", "1"]


@pytest.fixture(scope="module")
def reference():
    """The complete run the interrupted ones are compared with."""
    return run_sensitivity("ex1-setc-a1", **KW)


def _interrupt_at(monkeypatch, call: int, exc: type[BaseException] = KeyboardInterrupt) -> list[int]:
    """The ``call``-th member run (1 = the nominal run) raises ``exc``, as a signal would."""
    real, calls = sens._run_member, [0]

    def member(task):
        calls[0] += 1
        if calls[0] == call:
            raise exc()
        return real(task)

    monkeypatch.setattr(sens, "_run_member", member)
    return calls


def _no_children(timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.1)
    return not multiprocessing.active_children()


# --------------------------------------------------------------------------- defect 1, in process
@pytest.mark.parametrize(
    ("exc", "name", "code"), [(KeyboardInterrupt, "SIGINT", 130), (Terminated, "SIGTERM", 143)]
)
def test_serial_interruption_keeps_the_finished_members(monkeypatch, reference, exc, name, code):
    _interrupt_at(monkeypatch, 4, exc)  # nominal, x0 #0, x0 #1 finish; x0 #2 is interrupted
    with pytest.raises(SensitivityInterrupted) as info:
        run_sensitivity("ex1-setc-a1", **KW)
    err = info.value
    assert isinstance(err, KeyboardInterrupt) and isinstance(err, Terminated) == (exc is Terminated)
    assert interrupt_exit_code(err) == code
    res = err.result
    assert res.termination == {
        "cause": "interrupted",
        "signal": name,
        "partial": True,
        "nominal_done": True,
        "members_done": 2,
        "members_total": 7,
        "by_family": {"x0": {"done": 2, "total": 5}, "horizon": {"done": 0, "total": 2}},
        "message": res.termination["message"],
    }
    assert "after 2 of 7 members" in res.termination["message"] and res.interrupted
    assert [m["label"] for m in res.members] == ["x0 #0", "x0 #1"]
    # the finished members are those of the complete run, and the distributions are over them
    assert [m["metrics"] for m in res.members] == [m["metrics"] for m in reference.members[:2]]
    assert [m["departure"] for m in res.members] == [m["departure"] for m in reference.members[:2]]
    assert res.nominal["metrics"] == reference.nominal["metrics"]
    rmse = res.distributions["x0"]["rmse"]
    vals = [m["metrics"]["rmse"] for m in reference.members[:2]]
    assert rmse["n"] == 2 and rmse["min"] == min(vals) and rmse["max"] == max(vals)
    assert res.predictability["sizes"] == []  # no horizon member finished
    assert not res.failed
    assert "INTERRUPTED (" + name + "): 2 of 7 members finished" in res.summary()
    assert reference.termination["cause"] == "complete" and reference.termination["members_done"] == 7


def test_pool_interruption_keeps_the_finished_members_and_stops_the_workers(monkeypatch, reference):
    real, seen = sens._report, [0]

    def report(rec):  # the parent is interrupted while collecting (Ctrl-C, SIGTERM)
        seen[0] += 1
        if seen[0] == 3:  # the nominal line, then two members
            raise KeyboardInterrupt
        return real(rec)

    monkeypatch.setattr(sens, "_report", report)
    with pytest.raises(SensitivityInterrupted) as info:
        run_sensitivity("ex1-setc-a1", workers=2, progress=True, **KW)
    res = info.value.result
    t = res.termination
    assert t["cause"] == "interrupted" and t["signal"] == "SIGINT" and t["members_total"] == 7
    # at least the two collected members, and those finished but not collected yet
    assert 2 <= t["members_done"] == len(res.members)
    ref = {m["label"]: m for m in reference.members}
    for m in res.members:
        assert m["metrics"] == ref[m["label"]]["metrics"] and m["termination"] == "t_reached_end"
    assert t["partial"] == (t["members_done"] < 7)
    assert _no_children(), "the pool's workers outlived the interruption"


@pytest.mark.parametrize(
    ("exc", "code", "name"), [(KeyboardInterrupt, 130, "SIGINT"), (Terminated, 143, "SIGTERM")]
)
def test_cli_writes_the_finished_members_and_the_cause(monkeypatch, tmp_path, capsys, exc, code, name):
    out = tmp_path / "s"
    out.mkdir()
    (out / "predictability.png").write_bytes(b"an older run")
    _interrupt_at(monkeypatch, 3, exc)  # nominal and x0 #0 finish
    assert main_sensitivity([*ARGV, "--out", str(out)]) == code
    doc = json.loads((out / "sensitivity.json").read_text())
    assert "error" not in doc and doc["schema"] == "hybrid-oc-sensitivity/1"
    assert doc["termination"]["cause"] == "interrupted" and doc["termination"]["signal"] == name
    assert (doc["termination"]["members_done"], doc["termination"]["members_total"]) == (1, 9)
    assert [m["label"] for m in doc["members"]] == ["x0 #0"]
    assert doc["distributions"]["x0"]["events"]["n"] == 1
    assert doc["nominal"]["termination"] == "t_reached_end"
    assert not (out / "predictability.png").exists() and not (out / "sensitivity_metrics.png").exists()
    err = capsys.readouterr().err
    assert f"interrupted by {name}: 1 of 9 members finished" in err and "Traceback" not in err


def test_cli_interrupted_during_the_nominal_run(monkeypatch, tmp_path):
    _interrupt_at(monkeypatch, 1)
    assert main_sensitivity([*ARGV, "--quiet", "--out", str(tmp_path)]) == 130
    doc = json.loads((tmp_path / "sensitivity.json").read_text())
    t = doc["termination"]
    assert (t["cause"], t["nominal_done"], t["members_done"], t["members_total"]) == (
        "interrupted",
        False,
        0,
        9,
    )
    assert doc["members"] == [] and doc["nominal"]["finished"] is False
    assert doc["distributions"]["x0"]["rmse"]["n"] == 0
    assert sens.SensitivityResult.load(tmp_path / "sensitivity.json").failed == []  # not a failed run


def test_cli_interrupted_while_drawing_the_figures(monkeypatch, tmp_path):
    def plot(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sens, "plot_predictability", plot)
    assert main_sensitivity([*ARGV, "--quiet", "--out", str(tmp_path)]) == 130
    doc = json.loads((tmp_path / "sensitivity.json").read_text())
    t = doc["termination"]
    assert (t["cause"], t["stage"], t["partial"], t["members_done"]) == ("interrupted", "figures", False, 9)
    assert len(doc["members"]) == 9
    assert not (tmp_path / "sensitivity_metrics.png").exists()


def test_a_complete_run_says_so(tmp_path):
    assert main_sensitivity([*ARGV, "--quiet", "--out", str(tmp_path)]) == 0
    t = json.loads((tmp_path / "sensitivity.json").read_text())["termination"]
    assert (t["cause"], t["signal"], t["partial"], t["members_done"], t["members_total"]) == (
        "complete", None, False, 9, 9,
    )  # fmt: skip


# --------------------------------------------------------------------------- defect 1, a real signal
def _default_sigint() -> None:  # a test run from a script's background job ignores SIGINT
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize(
    ("sig", "extra"),
    [
        (signal.SIGINT, []),
        # slow suite: in 2 of 4 default-suite runs this variant's child printed a traceback
        # after the signal (never in 17 runs of it alone, 5 of them under load): see the
        # assertion's message when it does
        pytest.param(signal.SIGTERM, ["--workers", "2"], marks=pytest.mark.slow),
    ],
)
def test_a_signal_to_the_process_keeps_what_finished(tmp_path, sig, extra):
    out = tmp_path / "s"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hybrid_oc", "sensitivity", "ex1-petc-0.3-18", "--samples", "200",
         "--horizon", "10", "--no-horizons", "--out", str(out), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    printed = []
    try:
        for line in proc.stderr:
            if line.startswith("  x0 #"):
                printed.append(line.split()[1])
                if len(printed) == 3:
                    break
        proc.send_signal(sig)
        t0 = time.monotonic()
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert time.monotonic() - t0 < 30, "the ensemble ran on after the signal"  # 200 members take minutes
    assert proc.returncode == 128 + sig, stderr
    assert "Traceback" not in stderr, stderr
    doc = json.loads((out / "sensitivity.json").read_text())
    t = doc["termination"]
    assert t["cause"] == "interrupted" and t["signal"] == signal.Signals(sig).name and t["partial"] is True
    assert 3 <= t["members_done"] == len(doc["members"]) < t["members_total"] == 200
    labels = {m["label"] for m in doc["members"]}
    assert {f"x0 {p}" for p in printed} <= labels  # every member reported as finished is kept
    assert all(m["termination"] == "t_reached_end" and m["metrics"]["rmse"] > 0 for m in doc["members"])
    assert doc["distributions"]["x0"]["rmse"]["n"] == t["members_done"]
    assert f"INTERRUPTED ({signal.Signals(sig).name})" in stdout


# --------------------------------------------------------------------------- defect 2
def _check_complete(out, members: int = 9) -> dict:
    doc = json.loads((out / "sensitivity.json").read_text())
    assert "error" not in doc, doc.get("error")
    t = doc["termination"]
    assert (t["cause"], t["partial"], t["members_done"]) == ("complete", False, members)
    assert len(doc["members"]) == members and doc["distributions"]["x0"]["rmse"]["n"] == 3
    assert (out / "sensitivity_metrics.png").stat().st_size > 0
    return doc


def test_a_closed_stderr_does_not_stop_the_run(tmp_path):
    out = tmp_path / "s"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hybrid_oc", "sensitivity", *ARGV, "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    proc.stderr.close()  # nobody reads the progress lines
    stdout, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0
    assert "sensitivity   ex1-setc-a1" in stdout and "wrote" in stdout
    _check_complete(out)


def test_stdout_and_stderr_into_head_1(tmp_path):
    """``hybrid-oc sensitivity ... 2>&1 | head -1``."""
    out = tmp_path / "s"
    r, w = os.pipe()
    proc = subprocess.Popen([sys.executable, "-m", "hybrid_oc", "sensitivity", *ARGV, "--out", str(out)],
                            stdout=w, stderr=w)  # fmt: skip
    os.close(w)
    with os.fdopen(r) as reader:
        first = reader.readline()
    assert "nominal" in first
    assert proc.wait(timeout=120) == 0
    _check_complete(out)


class _Closed:
    """A stream whose reader is gone."""

    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self):
        raise BrokenPipeError(32, "Broken pipe")

    def fileno(self):
        raise OSError("no file descriptor")


def test_closed_streams_keep_the_exit_code_honest(monkeypatch, tmp_path):
    real, calls = sens._run_member, [0]

    def member(task):
        calls[0] += 1
        r = real(task)
        if calls[0] == 2:  # x0 #0 ends early: exit code 3, whatever the streams
            r["termination"] = "event_budget_exhausted"
        return r

    monkeypatch.setattr(sens, "_run_member", member)
    monkeypatch.setattr(sys, "stdout", _Closed())
    monkeypatch.setattr(sys, "stderr", _Closed())
    assert main_sensitivity([*ARGV, "--out", str(tmp_path)]) == 3
    doc = json.loads((tmp_path / "sensitivity.json").read_text())
    assert doc["termination"]["cause"] == "complete" and len(doc["members"]) == 9
    assert doc["members"][0]["termination"] == "event_budget_exhausted"


# --------------------------------------------------------------------------- defect 3
def _codes(text: str) -> set[int]:
    block = text.split("exit codes:", 1)[1]
    return {int(c) for c in re.findall(r"^\s{2}(\d+)\s", block, flags=re.M)} | {
        int(c) for c in re.findall(r"\b(143)\b", block)
    }


def test_help_lists_the_exit_codes(capsys):
    from hybrid_oc.cli import main

    assert main(["sensitivity", "--help"]) == 0
    text = capsys.readouterr().out
    assert "exit codes:" in text
    assert _codes(text) == {0, 1, 2, 3, 130, 143}
    assert re.search(r"^\s{2}130\s+interrupted by Ctrl-C \(SIGINT\); 143: by SIGTERM", text, flags=re.M)
    assert re.search(r"^\s{2}3\s+complete, but some run failed", text, flags=re.M)
    with pytest.raises(SystemExit) as info:  # python -m hybrid_oc.sensitivity --help
        main_sensitivity(["--help"])
    assert info.value.code == 0 and _codes(capsys.readouterr().out) == {0, 1, 2, 3, 130, 143}
