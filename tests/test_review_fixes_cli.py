"""Stops that keep the arc so far, outputs that describe one run, and input checked at
every entry point: Ctrl-C / SIGTERM / ``--max-wall`` end a run with its partial arc;
bad input found by an engine's set-up writes nothing; stale outputs go; arc files are
written atomically and read back only when sane; engine functions and the automaton
check what the scenario checks."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import hybrid_oc as hoc
from hybrid_oc.cli import main
from hybrid_oc.command import FilteredSquareWave
from hybrid_oc.engines._budget import StopRun
from hybrid_oc.engines.continuous import ContinuousOptions, simulate_continuous
from hybrid_oc.engines.exact import ExactOptions, simulate_exact
from hybrid_oc.engines.sampled import SampledOptions, simulate_sampled
from hybrid_oc.errors import ConfigError
from hybrid_oc.result import HybridArc, TerminationCause


def _run(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def raise_interrupt_wrapped_by_compiled_code(*a, **k):
    """What a signal handler's exception looks like when numba code returns under it."""
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt as exc:
        raise SystemError("CPUDispatcher returned a result with an exception set") from exc


def _strict(path):
    def bad(token):
        raise AssertionError(f"non-standard JSON constant {token}")

    return json.loads(path.read_text(), parse_constant=bad)


# ----------------------------------------------------------------------------- stop requests
def _stopper(at):
    def progress(t, events):
        if t > at:
            raise StopRun(TerminationCause.INTERRUPTED, f"stopped at t = {t!r}")

    return progress


ENGINE_CASES = [
    ("continuous", lambda aut, x0, T, p: simulate_continuous(aut, x0, T, progress=p)),
    ("sampled-compiled", lambda aut, x0, T, p: simulate_sampled(aut, x0, T, options=SampledOptions(compiled=True), progress=p)),
    ("sampled-python", lambda aut, x0, T, p: simulate_sampled(aut, x0, T, options=SampledOptions(compiled=False), progress=p)),
    ("exact-compiled", lambda aut, x0, T, p: simulate_exact(aut, x0, T, options=ExactOptions(compiled=True), progress=p)),
    ("exact-python", lambda aut, x0, T, p: simulate_exact(aut, x0, T, options=ExactOptions(compiled=False), progress=p)),
]  # fmt: skip


@pytest.mark.parametrize("name,run", ENGINE_CASES, ids=[c[0] for c in ENGINE_CASES])
def test_a_progress_callback_can_stop_every_engine_and_the_arc_so_far_is_kept(name, run):
    sc = hoc.get_scenario("example2")
    aut, x0, T = sc.automaton(), sc.x0, 40.0
    full = run(aut, x0, T, None)
    part = run(aut, x0, T, _stopper(5.0))
    assert part.termination is TerminationCause.INTERRUPTED and "stopped at" in part.message
    assert 5.0 < part.t_final < T
    k = len(part.events)
    assert 0 < k < len(full.events)
    # the partial arc is the full run's prefix (the same engine, the same events)
    np.testing.assert_array_equal(part.events.time, full.events.time[:k])
    np.testing.assert_array_equal(part.events.node, full.events.node[:k])
    assert np.all(part.events.time <= part.t_final)
    # and it is a whole arc: evaluated, measured, saved and read back
    assert np.all(np.isfinite(part.x(np.linspace(0.0, part.t_final, 7))))
    assert part.metrics().events == int(np.count_nonzero(part.events.time < part.horizon))


def test_sigterm_stops_a_cli_run_with_its_arc_so_far(tmp_path):
    """The real signal, in a subprocess: result.json with the events so far, arc.npz, exit 143."""
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hybrid_oc", "run", "example2", "--engine", "continuous", "--horizon", "400",
         "--no-plot", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    log = out / "progress.log"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if log.exists() and log.read_text().count("t = ") >= 1:  # the engine is running
            break
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 128 + signal.SIGTERM, err
    doc = _strict(out / "result.json")
    assert doc["termination"]["cause"] == "interrupted" and "SIGTERM" in doc["termination"]["message"]
    assert doc["exit_code"] == 143 and doc["t_final"] < 400
    arc = HybridArc.load(out / "arc.npz")
    assert len(arc.events) == len(doc["events"]) > 0 and arc.t_final == doc["t_final"]


def test_a_signal_during_the_outputs_still_leaves_a_result_json_that_says_so(tmp_path, capsys, monkeypatch):
    import hybrid_oc.plotting as plotting

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(plotting, "plot_arc", boom)
    out = tmp_path / "o"
    rc, _, _ = _run(["run", "ex1-setc-a1", "--horizon", "2", "--out", str(out)], capsys)
    doc = _strict(out / "result.json")
    assert rc == 130 and doc["exit_code"] == 130
    assert any("interrupted" in n for n in doc["notes"])
    assert len(doc["events"]) > 0  # the arc itself was complete


# ----------------------------------------------------------------------------- outputs of one run
def test_bad_input_found_by_the_engine_writes_nothing(tmp_path, capsys):
    spec = tmp_path / "ring.toml"
    spec.write_text(textwrap.dedent("""
        name = "ring"
        x0 = [0.1, 0.2, 0.3, 0.4]
        horizon = 2.0
        [network]
        edges = [[0, 1], [1, 2], [2, 3], [3, 0]]
        leaders = [0]
        [command]
        kind = "sinusoid"
        period = 10.0
    """))
    out = tmp_path / "o"
    out.mkdir()
    (out / "result.json").write_text("earlier")
    rc, _, err = _run(["run", str(spec), "--engine", "exact", "--out", str(out)], capsys)
    assert rc == 2 and "closed-form command" in err
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]
    assert (out / "result.json").read_text() == "earlier"


def test_a_new_run_removes_the_previous_runs_arc_and_figure(tmp_path, capsys):
    out = tmp_path / "o"
    assert _run(["run", "ex1-setc-a1", "--horizon", "2", "--out", str(out)], capsys)[0] == 0
    assert (out / "figure.png").exists()
    first_log = (out / "progress.log").read_text()
    assert _run(["run", "ex1-setc-a1", "--horizon", "1", "--no-plot", "--out", str(out)], capsys)[0] == 0
    assert not (out / "figure.png").exists()
    assert HybridArc.load(out / "arc.npz").horizon == 1.0
    assert (out / "progress.log").read_text().count("start") == 1 and first_log  # one run per log


def test_result_json_is_strict_and_lists_events_one_per_line(tmp_path, capsys):
    out = tmp_path / "o"
    _run(["run", "ex1-petc-0.2-3", "--horizon", "3", "--no-plot", "--out", str(out)], capsys)
    text = (out / "result.json").read_text()
    doc = _strict(out / "result.json")
    arc = HybridArc.load(out / "arc.npz")
    assert [e["time"] for e in doc["events"]] == arc.events.time.tolist()
    assert text.count('{"time": ') == len(doc["events"])


def test_sensitivity_and_verify_refuse_an_unusable_out_before_computing(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    rc, _, err = _run(["sensitivity", "ex1-setc-a1", "--samples", "2", "--out", str(afile)], capsys)
    assert rc == 2 and "--out" in err and "internal error" not in err
    out = tmp_path / "v"
    (out / "spectrum.png").mkdir(parents=True)
    rc, _, err = _run(["verify", "ex1-setc-a1", "--horizon", "1", "--out", str(out)], capsys)
    assert rc == 2 and "spectrum.png" in err


def test_help_gives_the_continuous_engines_defaults_in_force(capsys):
    main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    co = ContinuousOptions()
    assert f"rtol, >= 2.2e-14 (default: {co.rtol:g})" in text
    assert f"atol (default: {co.atol:g})" in text
    assert "max step [s] (default: none" in text


def test_one_based_labels_are_reported_as_written(tmp_path, capsys):
    spec = tmp_path / "ob.toml"
    spec.write_text(textwrap.dedent("""
        name = "ob"
        x0 = [0.1, 0.2, 0.3, 0.4]
        [network]
        one_based = true
        edges = [[1, 2], [2, 3], [3, 4]]
        leaders = [5]
    """))
    rc, _, err = _run(["run", str(spec), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "out of range 1..4 (one_based = true): 5" in err


def test_save_arcs_on_a_finished_sweep_runs_the_rows_without_their_arc(tmp_path, capsys):
    from hybrid_oc.sweep import SweepSpec, run_sweep

    spec = SweepSpec.from_grid("ex1-setc-a1", {"a": [1.0, 2.0], "horizon": [0.5]}, engine="sampled")
    first = run_sweep(spec, tmp_path, progress=False, max_workers=1)
    assert first.ran == 2
    again = run_sweep(spec, tmp_path, progress=False, max_workers=1, save_arcs=True)
    arcs = sorted(first.path.with_name(first.path.stem + "_arcs").glob("*.npz"))
    assert again.ran == 2 and len(arcs) == 2
    assert run_sweep(spec, tmp_path, progress=False, max_workers=1, save_arcs=True).ran == 0


# ----------------------------------------------------------------------------- arc files
def test_an_arc_without_trajectory_says_why_it_cannot_be_evaluated_or_saved(tmp_path):
    arc = hoc.simulate("ex1-petc-0.2-3", horizon=2.0, store=False)
    with pytest.raises(ConfigError, match="store=False"):
        arc.x(1.0)
    with pytest.raises(ConfigError, match="store=False"):
        arc.save(tmp_path / "a.npz")
    assert list(tmp_path.iterdir()) == []


def test_saving_to_a_directory_is_refused_and_leaves_no_stray_file(tmp_path, monkeypatch):
    arc = hoc.simulate("ex1-setc-a1", horizon=1.0)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="directory"):
        arc.save(".")
    assert list(tmp_path.iterdir()) == []
    assert arc.save("arc").resolve() == tmp_path / "arc.npz" and sorted(p.name for p in tmp_path.iterdir()) == ["arc.npz"]


@pytest.mark.parametrize(
    "field,corrupt,match",
    [
        ("ev_time", lambda a: a[::-1].copy(), "not sorted"),
        ("ev_time", lambda a: np.where(np.arange(a.size) == 3, np.nan, a), "not finite"),
        ("x0", lambda a: np.where(np.arange(a.size) == 0, np.nan, a), "x0 holds"),
    ],
)
def test_load_refuses_unsorted_or_non_finite_event_times_and_state(tmp_path, field, corrupt, match):
    arc = hoc.simulate("ex1-setc-a1", horizon=3.0)
    arc.save(tmp_path / "a.npz")
    with np.load(tmp_path / "a.npz") as z:
        arrays = {k: z[k] for k in z.files}
    arrays[field] = corrupt(arrays[field])
    np.savez_compressed(tmp_path / "b.npz", **arrays)
    with pytest.raises(ConfigError, match=match):
        HybridArc.load(tmp_path / "b.npz")


# ----------------------------------------------------------------------------- input checks
def _old_square_wave_states(cmd, kmax):
    """The filter recursion of FilteredSquareWave written out once more (the reference)."""
    table = [np.full(3, cmd.amplitude)]
    r = cmd.half / cmd.tau
    e = math.exp(-r)
    for kk in range(kmax):
        s = cmd.amplitude if kk % 2 == 0 else -cmd.amplitude
        z = table[kk] - s
        table.append(np.array([z[0] * e, (z[1] + z[0] * r) * e, (z[2] + z[1] * r + z[0] * r * r / 2) * e]) + s)
    return np.array(table)


def test_square_wave_states_over_many_half_periods_match_the_recursion():
    cmd = FilteredSquareWave(period=2.0, tau=0.3)
    K = 5000
    ref = _old_square_wave_states(FilteredSquareWave(period=2.0, tau=0.3), K)
    # asked for out of order, in pieces (the table grows by doubling)
    got = np.concatenate([cmd._states_at(np.array([K])), cmd._states_at(np.arange(K + 1))])
    np.testing.assert_array_equal(got[1:], ref)
    np.testing.assert_array_equal(got[0], ref[K])
    s, z, t_end = cmd.local_expansions(np.arange(K) * cmd.half)
    for k in (0, 1, 2, 777, K - 1):
        s1, z1, _, te1 = cmd.local_expansion(k * cmd.half)
        assert s1 == s[k] and np.array_equal(z1, z[k]) and te1 == t_end[k]


def test_a_long_horizon_exact_run_stops_at_its_event_budget(tmp_path, capsys):
    """10^5 half periods of the command: set-up linear in them (it was quadratic)."""
    out = tmp_path / "o"
    rc, _, _ = _run(["run", "ex1-setc-a1", "--engine", "exact", "--horizon", "1e6", "--Ts", "10",
                       "--max-events", "100", "--no-plot", "--out", str(out)], capsys)  # fmt: skip
    doc = _strict(out / "result.json")
    assert rc == 3 and doc["termination"]["cause"] == "event_budget_exhausted"
    assert len(doc["events"]) == 100 and "np.float64" not in doc["termination"]["message"]


def _aut():
    net = hoc.Network(3, [(0, 1), (1, 2)], leaders=[0])
    return hoc.HybridAutomaton(net, hoc.Constant(1.0), hoc.StaticCoupling(a=1.0), 0.05)


@pytest.mark.parametrize(
    "args,match",
    [
        (("net", None, "law", 0.05), "`command` must be a Command"),
        ((None, "cmd", "law", 0.05), "`network` must be a Network"),
        (("net", "cmd", "law", "0.05"), "`delta` must be a real number"),
        (("net", lambda t: t, "law", 0.05), "CallableCommand"),
    ],
)
def test_the_automaton_checks_its_parts(args, match):
    net = hoc.Network(3, [(0, 1), (1, 2)], leaders=[0])
    parts = {"net": net, "cmd": hoc.Constant(1.0), "law": hoc.StaticCoupling(a=1.0)}
    with pytest.raises(ConfigError, match=match):
        hoc.HybridAutomaton(*(parts.get(a, a) if isinstance(a, str) and a in parts else a for a in args))


@pytest.mark.parametrize(
    "engine,x0,T,match",
    [
        (simulate_sampled, [0, 0, 0], 1e13, "horizon"),
        (simulate_sampled, [0, 0, 0], 1e7, "MAX_SAMPLES"),
        (simulate_continuous, "abc", 2.0, "x0"),
        (simulate_continuous, [1j, 0, 0], 2.0, "x0"),
        (simulate_exact, [0, 0, 0], "2", "horizon"),
        (simulate_continuous, [0, 0, 0], True, "horizon"),
        (simulate_exact, [1e10, 0, 0], 2.0, r"magnitude <= 1e\+09"),
    ],
)
def test_engine_functions_check_what_a_scenario_checks(engine, x0, T, match):
    with pytest.raises(ConfigError, match=match):
        engine(_aut(), x0, T)


def test_engine_functions_refuse_what_is_not_an_automaton():
    with pytest.raises(ConfigError, match="HybridAutomaton"):
        simulate_exact("ex1-setc-a1", [0.0] * 4, 1.0)


def test_tie_tol_is_a_round_off_window_not_a_model_parameter():
    with pytest.raises(ConfigError, match="tie_tol"):
        hoc.simulate("example1", horizon=1.0, tie_tol=1e3)
    with pytest.raises(ConfigError, match="tie_tol"):
        ExactOptions(tie_tol=1e-3)
    assert ContinuousOptions(tie_tol=1e-6).tie_tol == 1e-6


def test_run_restores_the_signal_handlers(tmp_path, capsys):
    """``run`` installs its SIGINT/SIGTERM handlers for its own duration only."""
    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    assert _run(["run", "ex1-setc-a1", "--horizon", "1", "--no-plot", "--out", str(tmp_path / "o")], capsys)[0] == 0
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_event_order_check_fails_on_a_non_finite_event_time():
    import dataclasses

    from hybrid_oc.testing import check_event_times_increase

    arc = hoc.simulate("ex1-petc-0.2-3", horizon=2.0)
    t = arc.events.time.copy()
    t[3] = np.nan
    bad = dataclasses.replace(arc, events=dataclasses.replace(arc.events, time=t))
    with pytest.raises(AssertionError, match="not finite"):
        check_event_times_increase(bad)
    assert check_event_times_increase(arc)["min_inter_event"] > 0


def test_verify_reports_a_blown_up_run_instead_of_failing(tmp_path, capsys):
    """A sampled run that diverges (Ts too large for the filters): verify says so, exit 3."""
    out = tmp_path / "v"
    with np.errstate(all="ignore"):
        rc, _, err = _run(["verify", "ex2-petc-0.3-18", "--engine", "sampled", "--Ts", "0.005",
                                "--no-plot", "--out", str(out)], capsys)  # fmt: skip
    assert rc == 3, err
    doc = json.loads((out / "verify.json").read_text())
    assert doc["summary"]["termination"] == "state_not_finite" and doc["summary"]["complete"] is False


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_a_fifo_as_scenario_file_is_refused_instead_of_blocking(tmp_path, capsys):
    fifo = tmp_path / "spec.toml"
    os.mkfifo(fifo)
    rc, _, err = _run(["run", str(fifo), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "not a regular file" in err


@pytest.mark.parametrize(
    "command",
    [FilteredSquareWave(), hoc.Sinusoid(period=7.0), hoc.command.SmoothStep(start_level=0.0, end_level=1.0,
                                                                          t_start=20.0, duration=30.0)],
    ids=["square", "sinusoid", "smooth_step"],
)
def test_command_samples_in_blocks_are_the_whole_horizon_values(command):
    """The sampled engine evaluates the command block by block (a run that stops early
    evaluates only what it used); every entry equals the whole-horizon evaluation."""
    from hybrid_oc.engines.sampled import _CHUNK, _GL, _command_samples, _CommandSamples

    Ts = 1e-3
    tk = np.arange(2 * _CHUNK + 1234 + 1) * Ts
    cs = _CommandSamples(command, tk, Ts, at_samples=True)
    for stop in (1, 5, _CHUNK + 3, tk.size - 1):
        cs.upto(stop)
    assert cs.filled == tk.size - 1
    np.testing.assert_array_equal(cs.gl0, command.value(tk[:-1] + _GL[0] * Ts))
    np.testing.assert_array_equal(cs.gl1, command.value(tk[:-1] + _GL[1] * Ts))
    np.testing.assert_array_equal(cs.at_tk, _command_samples(command, tk))


def test_a_sampled_run_that_stops_early_evaluates_only_its_own_samples():
    from hybrid_oc.engines.sampled import _CHUNK

    seen = []

    def value(t):
        seen.append(np.size(t))
        return np.sin(np.asarray(t, dtype=float))

    cmd = hoc.command.CallableCommand(value=value, derivative=np.cos, value_bound=1.0, derivative_bound=1.0)
    sc = hoc.get_scenario("ex1-setc-a1")
    aut = hoc.HybridAutomaton(sc.network, cmd, sc.coupling, sc.delta)
    arc = simulate_sampled(aut, sc.x0, 10000.0, options=SampledOptions(max_events=10))
    assert arc.termination is TerminationCause.EVENT_BUDGET_EXHAUSTED and arc.t_final < 1.0
    # one block of samples (of 10^7 in the horizon), not the whole horizon
    assert 0 < sum(n for n in seen if n > 1) <= 3 * _CHUNK


def test_a_progress_callback_can_stop_the_precise_engine():
    from hybrid_oc.engines.precise import simulate_precise

    sc = hoc.get_scenario("ex1-setc-a1")
    aut = sc.automaton()
    full = simulate_precise(aut, sc.x0, 3.0)
    part = simulate_precise(aut, sc.x0, 3.0, progress=_stopper(1.5))
    assert part.termination is TerminationCause.INTERRUPTED and 1.5 < part.t_final < 3.0
    k = len(part.events)
    assert 0 < k < len(full.events)
    np.testing.assert_array_equal(part.events.time, full.events.time[:k])


def test_a_signal_inside_compiled_code_counts_as_an_interrupt(tmp_path, capsys, monkeypatch):
    """A handler's exception raised while numba code returns reaches Python as a
    SystemError caused by it: still an interrupt (exit 130), not an internal error."""
    sim = sys.modules["hybrid_oc.simulate"]  # the module (the package exports the function)
    monkeypatch.setattr(sim, "simulate", raise_interrupt_wrapped_by_compiled_code)
    out = tmp_path / "o"
    rc, _, err = _run(["run", "ex1-setc-a1", "--horizon", "1", "--out", str(out)], capsys)
    doc = _strict(out / "result.json")
    assert rc == 130 and doc["termination"]["cause"] == "interrupted", err


def test_two_sigterms_abort_at_once_and_still_leave_a_result_json(tmp_path):
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hybrid_oc", "run", "ex2-petc-0.3-18", "--engine", "exact", "--horizon", "100000",
         "--quiet", "--no-plot", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None and not (out / "progress.log").exists():
        time.sleep(0.2)
    time.sleep(1.0)
    for _ in range(4):  # the second aborts; those during its last words are ignored
        proc.send_signal(signal.SIGTERM)
        time.sleep(0.3)
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 143, err
    doc = _strict(out / "result.json")
    assert doc["termination"]["cause"] == "interrupted" and doc["exit_code"] == 143


def test_stop_run_cannot_claim_the_horizon():
    with pytest.raises(ValueError, match="t_reached_end"):
        StopRun(TerminationCause.T_REACHED_END, "done")


def test_the_exact_engine_refuses_a_command_table_it_cannot_build(tmp_path, capsys):
    rc, _, err = _run(["run", "ex1-setc-a1", "--engine", "exact", "--horizon", "1e8", "--Ts", "100",
                       "--out", str(tmp_path / "o")], capsys)  # fmt: skip
    assert rc == 2 and "switches up to horizon" in err and not (tmp_path / "o").exists()  # nor an empty --out


def test_a_scenario_named_like_the_writers_placeholder_keeps_its_name(tmp_path):
    from pathlib import Path

    from hybrid_oc.cli import _write_json

    doc = {"scenario": {"name": "\x00events\x00"}, "events": [{"time": 1.0, "node": 0, "jump": 1, "slope": 2.0}]}
    _write_json(Path(tmp_path / "r.json"), doc)
    assert json.loads((tmp_path / "r.json").read_text()) == doc


def test_verify_leaves_no_figure_of_an_earlier_run(tmp_path, capsys):
    from hybrid_oc.cli import _VERIFY_FILES

    out = tmp_path / "v"
    out.mkdir()
    for name in _VERIFY_FILES:
        (out / name).write_bytes(b"old")
    rc, _, err = _run(["verify", "ex1-setc-a1", "--horizon", "1", "--out", str(out)], capsys)
    assert rc == 0, err
    assert all(p.read_bytes() != b"old" for p in out.iterdir())


def test_a_long_horizon_is_checked_with_the_Ts_given_beside_it(tmp_path, capsys):
    # 2e5 s at the default 1 ms would be 2e8 samples (refused); at --Ts 1 it is 2e5
    rc, _, err = _run(["run", "example1", "--engine", "sampled", "--horizon", "200000", "--Ts", "1", "--max-events",
                       "50", "--no-plot", "--out", str(tmp_path / "o")], capsys)  # fmt: skip
    assert rc == 3, err
    doc = json.loads((tmp_path / "o" / "result.json").read_text())
    assert doc["options"]["Ts"] == 1.0 and doc["termination"]["cause"] == "event_budget_exhausted"
    rc, _, err = _run(["run", "example1", "--engine", "sampled", "--horizon", "200000", "--out", str(tmp_path / "p")],
                      capsys)  # fmt: skip
    assert rc == 2 and "(0.001)" in err and not (tmp_path / "p").exists()


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["sweep", "SPEC", "--scheduler-timeout", "5"], "--scheduler-timeout applies only with --scheduler"),
        (["sweep", "SPEC", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers sizes the local"),
        (["sensitivity", "ex1-setc-a1", "--no-horizons", "--horizon-samples", "5"], "which --no-horizons skips"),
    ],
    ids=["timeout-without-scheduler", "workers-with-scheduler", "horizon-samples-without-horizons"],
)
def test_options_that_cannot_act_together_are_refused(tmp_path, capsys, argv, words):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nbase = "ex1-setc-a1"\nengine = "exact"\nhorizon = 1.0\n[grid]\na = [1.0, 2.0]\n')
    argv = [str(spec) if a == "SPEC" else a for a in argv]
    rc, _, err = _run([*argv, "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and words in err
    assert not (tmp_path / "o").exists()
