"""`hybrid-oc verify` ends with a verify.json that names its termination, whatever stops
it: an interrupted simulation (the arc so far kept in arc.npz), a signal during the
checks or while the figures are drawn, a failing verification."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import hybrid_oc as hoc
from hybrid_oc.cli import EXIT_INTERNAL, main

ROOT = Path(__file__).resolve().parents[1]


def test_sigint_during_the_simulation_keeps_the_arc_and_says_so(tmp_path):
    out = tmp_path / "v"
    hoc.simulate("ex1-setc-a1", engine="exact", horizon=0.5)  # the kernels loaded
    proc = subprocess.Popen(
        [sys.executable, "-m", "hybrid_oc", "verify", "example1", "--engine", "exact", "--horizon", "1e6",
         "--max-events", "100000000", "--Ts", "1", "--quiet", "--out", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.time() + 60
    while not (out / "progress.log").exists() and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    doc = json.loads((out / "verify.json").read_text())
    assert doc["verified"] is False and doc["termination"]["cause"] == "interrupted" and doc["exit_code"] == 130
    assert doc["arc"]["events"] > 0 and doc["arc"]["t_final"] < 1e6
    arc = hoc.HybridArc.load(out / "arc.npz")
    assert len(arc.events) == doc["arc"]["events"] and arc.termination.value == "interrupted"
    assert "Not verified" in err and "arc.npz" in err


@pytest.mark.parametrize("when", ["checks", "figures"])
def test_sigterm_during_the_verification_is_noted_in_verify_json(tmp_path, monkeypatch, capsys, when):
    from analysis import verify as V

    if when == "checks":
        real = V.verify_arc

        def interrupted_checks(arc, **kw):
            os.kill(os.getpid(), signal.SIGTERM)  # the real signal, through the CLI's handler
            time.sleep(5)  # the handler raises before this ends
            return real(arc, **kw)

        monkeypatch.setattr(V, "verify_arc", interrupted_checks)
    else:
        real_plot = V.VerifyReport.plot

        def interrupted_plot(self, out_dir, *a, **kw):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
            return real_plot(self, out_dir, *a, **kw)

        monkeypatch.setattr(V.VerifyReport, "plot", interrupted_plot)
    out = tmp_path / "v"
    rc = main(["verify", "ex1-setc-a1", "--engine", "exact", "--horizon", "2", "--out", str(out)])
    assert rc == 143
    doc = json.loads((out / "verify.json").read_text())
    assert doc["exit_code"] == 143
    if when == "checks":
        assert doc["verified"] is False and doc["termination"]["cause"] == "interrupted"
    else:  # the checks are there, and the note names the figures that are missing
        assert doc["checks"] and any("SIGTERM while the figures were drawn" in n for n in doc["notes"])
        assert "spectrum.png" in doc["notes"][-1]
    assert "interrupted by SIGTERM" in capsys.readouterr().err


def test_a_failing_verification_writes_its_cause(tmp_path, monkeypatch, capsys):
    from analysis import verify as V

    def broken(arc, **kw):
        raise RuntimeError("boom")

    monkeypatch.setattr(V, "verify_arc", broken)
    out = tmp_path / "v"
    assert main(["verify", "ex1-setc-a1", "--engine", "exact", "--horizon", "2", "--out", str(out)]) == EXIT_INTERNAL
    doc = json.loads((out / "verify.json").read_text())
    assert doc["termination"] == {"cause": "error", "message": "the verification failed: RuntimeError: boom"}
    assert doc["exit_code"] == EXIT_INTERNAL and "boom" in capsys.readouterr().err


def test_a_signal_during_the_arc_save_leaves_no_partial_file(tmp_path):
    """The abort of a signal while the outputs are written ends the process at once
    (os._exit); the half-written arc.npz.tmp goes with it."""
    out = tmp_path / "o"
    code = f"""
import os, signal, sys, time
import hybrid_oc.result as R
def save(self, path):
    with open(str(path) + ".tmp", "wb") as f:
        f.write(b"partial")
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(10)
R.HybridArc.save = save
from hybrid_oc.cli import main
sys.exit(main(["run", "ex1-setc-a1", "--engine", "exact", "--horizon", "2", "--no-plot", "--quiet", "--out", {str(out)!r}]))
"""
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 143, proc.stderr
    assert not (out / "arc.npz.tmp").exists() and not (out / "arc.npz").exists()
    doc = json.loads((out / "result.json").read_text())
    assert doc["exit_code"] == 143 and any("interrupted (SIGTERM) while the outputs were written" in n for n in doc["notes"])


def test_an_interrupt_wrapped_by_compiled_code_is_an_interrupt(tmp_path, monkeypatch):
    """A signal handled while numba code runs reaches Python as a SystemError whose cause
    is the interrupt: verify exits 130 with its note, not as an internal error."""
    from analysis import verify as V
    from tests.test_review_fixes_cli import raise_interrupt_wrapped_by_compiled_code

    monkeypatch.setattr(V, "verify_arc", raise_interrupt_wrapped_by_compiled_code)
    out = tmp_path / "v"
    assert main(["verify", "ex1-setc-a1", "--engine", "exact", "--horizon", "2", "--out", str(out)]) == 130
    doc = json.loads((out / "verify.json").read_text())
    assert doc["termination"]["cause"] == "interrupted" and doc["exit_code"] == 130
