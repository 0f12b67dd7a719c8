"""Command-line conventions: version, ``python -m``, help with defaults, exit codes, one
spelling of termination causes, node numbering, early stops that still write
``result.json``, runaway stops, pandas export, spreadsheet-safe labels, trusted extras,
and figures that stay readable at 10^4 nodes."""

from __future__ import annotations

import csv
import io
import json
import re
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import hybrid_oc as hoc
from hybrid_oc.cli import EXIT_CODES, main
from hybrid_oc.plotting import plot_arc
from hybrid_oc.sweep import SweepSpec, load_results, main_sweep, read_table, run_sweep


def _strict_json(path):
    def bad(token):
        raise AssertionError(f"non-standard JSON constant {token}")

    return json.loads(path.read_text(), parse_constant=bad)


def _run(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


# ----------------------------------------------------------------------------- version, -m, help
def test_version_and_python_m(capsys):
    """``--version`` and ``python -m hybrid_oc`` (a subprocess: the real entry point)."""
    assert main(["--version"]) == 0
    assert hoc.__version__ in capsys.readouterr().out
    r = subprocess.run(
        [sys.executable, "-m", "hybrid_oc", "list"], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0 and "ex2-petc-0.3-18" in r.stdout
    r = subprocess.run(
        [sys.executable, "-m", "hybrid_oc", "--version"], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0 and r.stdout.startswith(f"hybrid-oc {hoc.__version__}")


def _option_blocks(help_text: str) -> dict[str, str]:
    """``{"--flag": its help text}`` from an argparse help page (options section only)."""
    body = help_text.split("\nexit codes:")[0]
    blocks: dict[str, str] = {}
    current = None
    for line in body.splitlines():
        m = re.match(r"^  (-\w, )?(--[\w-]+)", line)
        if m:
            current = m.group(2)
            blocks[current] = line
        elif current and line.startswith("    "):
            blocks[current] += " " + line.strip()
        else:
            current = None
    return blocks


@pytest.mark.parametrize("sub", ["run", "verify", "sweep"])
def test_every_option_has_help_with_its_default(sub, capsys):
    assert main([sub, "--help"]) == 0
    blocks = _option_blocks(capsys.readouterr().out)
    assert len(blocks) >= (8 if sub == "sweep" else 20), sorted(blocks)
    missing = [f for f, text in blocks.items() if f != "--help" and "default" not in text]
    assert not missing, [blocks[f] for f in missing]


def test_help_epilog_documents_exit_codes_and_numbering(capsys):
    assert main(["run", "--help"]) == 0
    out = capsys.readouterr().out
    for code in EXIT_CODES:
        assert f"\n  {code} " in out, code
    assert "N1..Nn" in out and "0-based" in out and "--max-wall" in out and "--no-plot" in out
    assert main(["sweep", "--help"]) == 0
    assert "--trust-extras" in capsys.readouterr().out


# ----------------------------------------------------------------------------- one spelling
def test_termination_spelled_as_the_enum_value_everywhere(tmp_path, capsys):
    out = tmp_path / "o"
    rc, stdout, _ = _run(["run", "ex1-setc-a1", "--engine", "sampled", "--horizon", "0.5", "--no-plot",
                          "--out", str(out)], capsys)  # fmt: skip
    assert rc == 0
    assert "termination: t_reached_end" in stdout and "T_REACHED_END" not in stdout
    doc = _strict_json(out / "result.json")
    assert doc["termination"]["cause"] == "t_reached_end" and doc["exit_code"] == 0
    assert "figure not drawn (--no-plot)" in doc["notes"] and not (out / "figure.png").exists()
    # printed tables label nodes N1..Nn; files keep 0-based indices
    assert "N1: " in stdout and "N4: " in stdout and "N0" not in stdout
    assert {e["node"] for e in doc["events"]} <= {0, 1, 2, 3}  # 0-based in files
    res = run_sweep(
        SweepSpec.from_grid("ex1-setc-a1", {"horizon": [0.5]}, engine="sampled"), tmp_path, progress=False
    )
    assert res.rows[0]["termination"] == "t_reached_end"
    assert "T_REACHED_END" not in (tmp_path / "sweep.csv").read_text()


def test_legacy_upper_case_causes_are_read_as_values(tmp_path):
    res = run_sweep(
        SweepSpec.from_grid("ex1-setc-a1", {"horizon": [0.5]}, engine="sampled"), tmp_path, progress=False
    )
    recs = list(csv.reader(io.StringIO((tmp_path / "sweep.csv").read_text(), newline="")))
    cut = recs[0].index("row_sha")  # a table written before the checksum column
    legacy = [r[:cut] + r[cut + 1 :] for r in recs]
    legacy[1][legacy[0].index("termination")] = "T_REACHED_END"
    buf = io.StringIO()
    csv.writer(buf).writerows(legacy)
    (tmp_path / "sweep.csv").write_text(buf.getvalue())
    assert read_table(tmp_path / "sweep.csv")[0]["termination"] == "t_reached_end"
    assert res.rows[0]["status"] == "ok"


# ----------------------------------------------------------------------------- early stops
def test_budget_stop_before_the_first_sample_still_writes_result(tmp_path, capsys):
    out = tmp_path / "o"
    rc, stdout, err = _run(["run", "example1", "--delta", "1e-9", "--engine", "exact", "--max-events", "300",
                            "--out", str(out)], capsys)  # fmt: skip
    assert rc == 3, err
    assert "Traceback" not in err
    doc = _strict_json(out / "result.json")
    assert doc["termination"]["cause"] == "event_budget_exhausted"
    assert doc["exit_code"] == 3 and doc["t_final"] < 1e-3
    assert doc["options"]["max_events"] == 300
    # no sample of the 1 ms grid before the stop: the grid metrics are null, the
    # closed-form ones and the counts are there, and a note says why
    m = doc["metrics"]
    assert m["rmse"] is None and m["effort"] is None and m["peak_u"] is None
    assert m["events"] == 300 and sum(m["events_per_node"]) == 300
    assert m["rmse_exact"] is not None and m["rmse_exact"] > 0
    assert any(n.startswith("metrics: no sample of the grid") for n in doc["notes"]), doc["notes"]
    assert "termination: event_budget_exhausted" in stdout


def test_blow_up_is_drawn_up_to_the_last_finite_state(tmp_path, capsys):
    out = tmp_path / "o"
    rc, _, err = _run(["run", "ex1-setc-a1", "--a", "1e6", "--engine", "sampled", "--horizon", "2",
                            "--out", str(out)], capsys)  # fmt: skip
    assert rc == 3, err
    doc = _strict_json(out / "result.json")  # strict JSON: inf metrics become null
    assert doc["termination"]["cause"] == "state_not_finite"
    assert (out / "figure.png").stat().st_size > 10_000
    assert any("drawn up to t =" in n for n in doc["notes"]), doc["notes"]
    assert "RuntimeWarning" not in err


def test_max_wall_stops_a_runaway_run_and_progress_reaches_log_and_pipe(tmp_path, capsys):
    out = tmp_path / "o"
    t0 = time.perf_counter()
    # a budget the projection cannot exceed, so that only the wall-time limit stops it
    rc, _, err = _run(["run", "example1", "--delta", "1e-9", "--engine", "exact", "--max-wall", "2.5",
                       "--max-events", "1000000000000", "--out", str(out)], capsys)  # fmt: skip
    # the run stops after 2.5 s; writing the outputs of the arc so far (10^5-10^6 events)
    # takes longer
    assert time.perf_counter() - t0 < 90
    assert rc == 3
    doc = _strict_json(out / "result.json")
    assert doc["termination"]["cause"] == "wall_time_exceeded"
    assert "max_wall" in doc["termination"]["message"]
    # the arc so far is kept: its events, t_final and arc file
    assert len(doc["events"]) > 1000 and 0 < doc["t_final"] < 40
    arc = hoc.HybridArc.load(out / "arc.npz")
    assert len(arc.events) == len(doc["events"]) and arc.t_final == doc["t_final"]
    log = (out / "progress.log").read_text()
    assert "t = " in log and "wall_time_exceeded" in log
    assert "t = " in err  # stderr is not a terminal here: plain progress lines still appear


def test_verify_exit_code_gates_on_the_hypotheses(tmp_path, capsys):
    arc = hoc.simulate("ex1-petc-0.2-3", engine="sampled", horizon=2.0)
    arc.save(tmp_path / "petc.npz")
    rc, _, err = _run(["verify", str(tmp_path / "petc.npz"), "--out", str(tmp_path / "v")], capsys)
    assert rc == 3 and "gao.iii" in err  # slow variation (iii) fails on PETC (README)
    assert (tmp_path / "v" / "verify.json").exists()
    rc, _, err = _run(["verify", "ex1-setc-a1", "--engine", "sampled", "--horizon", "2", "--out",
                       str(tmp_path / "w")], capsys)  # fmt: skip
    assert rc == 0, err


# ----------------------------------------------------------------------------- sweeps
def test_results_to_pandas(tmp_path):
    pd = pytest.importorskip("pandas")
    spec = SweepSpec.from_grid("ex1-setc-a1", {"a": [1.0, 2.0], "horizon": [0.5]}, engine="sampled")
    res = run_sweep(spec, tmp_path, progress=False, max_workers=1)
    df = load_results(res.path)
    assert isinstance(df, pd.DataFrame) and len(df) == 2
    assert list(df["p.a"]) == [1.0, 2.0] and list(df["termination"]) == ["t_reached_end"] * 2
    assert "row_sha" not in df.columns
    assert res.to_pandas()["events"].tolist() == df["events"].tolist()


def test_labels_are_neutralised_for_spreadsheets(tmp_path):
    runs = [{"label": "=HYPERLINK(1)", "a": 1.0}, {"label": "-2+3", "a": 2.0}, {"label": "'quoted", "a": 3.0},
            {"label": "plain", "a": 4.0}]  # fmt: skip
    spec = SweepSpec.from_grid("ex1-setc-a1", {"horizon": [0.5]}, runs=runs, engine="sampled")
    run_sweep(spec, tmp_path, progress=False, max_workers=1)
    raw = (tmp_path / "sweep.csv").read_text()
    assert ",'=HYPERLINK(1)," in raw and ",'-2+3," in raw and ",''quoted," in raw and ",plain," in raw
    assert ",=HYPERLINK" not in raw
    labels = [r["label"] for r in read_table(tmp_path / "sweep.csv")]
    assert labels == ["=HYPERLINK(1)", "-2+3", "'quoted", "plain"]
    assert [r["p.a"] for r in read_table(tmp_path / "sweep.csv")] == [1.0, 2.0, 3.0, 4.0]  # numbers untouched


def _extra(arc):
    return {"n_jumps": int(arc.jump_times.size)}


def test_extras_run_only_when_trusted(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(textwrap.dedent(
        """\
        [sweep]
        base = "ex1-setc-a1"
        engine = "sampled"
        extras = ["tests.test_cli_conventions:_extra"]
        [grid]
        horizon = [0.5]
        """
    ))  # fmt: skip
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "--trust-extras" in capsys.readouterr().err
    assert not (tmp_path / "o" / "s.csv").exists()
    assert main_sweep(spec, tmp_path / "o", quiet=True, trust_extras=True, workers=1) == 0
    assert read_table(tmp_path / "o" / "s.csv")[0]["x.n_jumps"] >= 1


def test_sweep_exit_code_3_when_rows_stop_early(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text("[sweep]\nbase='example1'\nengine='exact'\n[grid]\ndelta=[1e-9]\nmax_events=[50]\n")
    assert main_sweep(spec, tmp_path / "o", quiet=True, workers=1) == 3
    row = read_table(tmp_path / "o" / "s.csv")[0]
    assert row["status"] == "terminated" and row["termination"] == "event_budget_exhausted"


# ----------------------------------------------------------------------------- figures
def test_small_network_figure_labels_nodes_from_1(tmp_path):
    arc = hoc.simulate("ex1-setc-a1", engine="sampled", horizon=0.5)
    fig = plot_arc(arc)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["c(t)", "N1", "N2", "N3", "N4"]
    assert [t.get_text() for t in fig.axes[3].get_yticklabels()] == ["N1", "N2", "N3", "N4"]


def test_large_network_figure_is_banded_and_fast(tmp_path):
    n = 10_000
    edges = [(i, (i + 1) % n) for i in range(n)]
    net = hoc.Network(n, edges, leaders=[0])
    sc = hoc.Scenario("ring", net, np.random.default_rng(1).uniform(-1, 1, n), hoc.FilteredSquareWave(),
                      hoc.StaticCoupling(1.0), delta=0.05, horizon=0.05, engine="sampled")  # fmt: skip
    arc = hoc.simulate(sc)
    t0 = time.perf_counter()
    fig = plot_arc(arc, tmp_path / "big.png")
    assert time.perf_counter() - t0 < 30
    for ax in fig.axes[:3]:
        assert len(ax.get_legend().get_texts()) <= 4  # bands and median, no 10^4-entry legend
    assert (tmp_path / "big.png").stat().st_size > 10_000
    assert len(fig.axes[3].images) == 1  # the event density map
