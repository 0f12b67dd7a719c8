"""Scenarios by name and from TOML, overrides, and the `hybrid-oc` command line."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hybrid_oc as hoc
from hybrid_oc.cli import main
from hybrid_oc.errors import ConfigError, ScenarioError

GOOD = """
name = "tiny"
delta = 0.05
horizon = 1.0
x0 = [0.5, -0.3, 0.8]

[network]
edges = [[1, 2], [2, 3]]
leaders = [1]
one_based = true

[command]
kind = "sinusoid"
period = 2.0

[coupling]
kind = "petc"
a_min = 0.3
a_max = 18
eps = 0.08
remark4 = "mirror"

[engine]
kind = "continuous"
rtol = 1e-9
"""


def test_every_table_configuration_is_named():
    assert set(hoc.TABLE1) | set(hoc.TABLE2) <= set(hoc.SCENARIOS)
    sc = hoc.get_scenario("ex2-petc-0.3-18")
    assert sc.network.n == 6 and sc.delta == 0.01 and sc.coupling.eps == 0.02
    assert sc.coupling.weight_box() == (0.3, 18.0)


def test_overrides():
    sc = hoc.get_scenario("example1").with_overrides(coupling="setc", a=5.0, horizon=3.0)
    assert isinstance(sc.coupling, hoc.StaticCoupling) and sc.coupling.a == 5.0 and sc.horizon == 3.0
    sc = hoc.get_scenario("ex1-setc-a1").with_overrides(coupling="petc", a_max=18.0, remark4="mirror")
    assert sc.coupling.a_max == 18.0 and sc.coupling.remark4 == "mirror"
    with pytest.raises(ConfigError, match="SETC"):
        hoc.get_scenario("ex1-setc-a1").with_overrides(a_max=3.0)
    with pytest.raises(ConfigError, match="unknown scenario"):
        hoc.get_scenario("ex3")


def test_toml_scenario_roundtrip(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(GOOD)
    sc = hoc.load_scenario(p)
    assert sc.network.leaders == (0,) and sc.network.edges.tolist() == [[0, 1], [1, 2]]
    assert sc.coupling.remark4 == "mirror" and sc.engine_options == {"rtol": 1e-9}
    arc = hoc.simulate(p)
    assert arc.success and arc.options["rtol"] == 1e-9


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (("a_max = 18", "a_max = -18"), "a_max"),
        (("delta = 0.05", "delta = 0.05\ncolour = 1"), "colour"),
        (("x0 = [0.5, -0.3, 0.8]", "x0 = [0.5, -0.3]"), "x0"),
        (("leaders = [1]", "leaders = [9]"), "leaders"),
        (('kind = "sinusoid"', 'kind = "triangle"'), "command.kind"),
        (("rtol = 1e-9", "rtoll = 1e-9"), "rtoll"),
        (("edges = [[1, 2], [2, 3]]", "edges = [[1, 2]]"), "connected"),
        (("[coupling]", "[coupling\n"), "TOML"),
    ],
)
def test_malformed_scenario_files_name_the_field(tmp_path, edit, field):
    p = tmp_path / "bad.toml"
    p.write_text(GOOD.replace(*edit))
    with pytest.raises(ConfigError, match=field):
        hoc.simulate(p)


def test_cli_run_writes_result_arc_and_figure(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["run", "example1", "--coupling", "setc", "--a", "5", "--horizon", "3", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "RMSE" in printed and "total events" in printed
    doc = json.loads((out / "result.json").read_text())
    assert doc["scenario"]["coupling"] == {"kind": "setc", "a": 5.0}
    for key in ("rmse", "effort", "events", "peak_u", "rmse_exact", "effort_exact"):
        assert key in doc["metrics"]
    times = [e["time"] for e in doc["events"]]
    assert times == sorted(times) and len(times) == doc["metrics"]["events"]
    assert {e["node"] for e in doc["events"]} <= {0, 1, 2, 3}
    assert doc["termination"]["cause"] == "t_reached_end"
    assert (out / "figure.png").stat().st_size > 10_000
    arc = hoc.HybridArc.load(out / "arc.npz")
    assert len(arc.events) == doc["metrics"]["events"]
    assert np.isclose(arc.metrics().rmse, doc["metrics"]["rmse"])


def test_cli_sampled_engine_and_errors(tmp_path, capsys):
    rc = main(["run", "ex1-petc-0.3-18", "--engine", "sampled", "--Ts", "0.0005", "--horizon", "1",
               "--out", str(tmp_path / "s")])  # fmt: skip
    assert rc == 0
    doc = json.loads((tmp_path / "s" / "result.json").read_text())
    assert doc["engine"] == "sampled" and doc["options"]["Ts"] == 0.0005
    assert main(["run", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "unknown scenario" in capsys.readouterr().err
    assert main(["run", "example1", "--delta", "-1", "--out", str(tmp_path / "x")]) == 2
    assert "delta" in capsys.readouterr().err


def test_console_script_is_installed():
    r = subprocess.run([sys.executable, "-m", "hybrid_oc.cli", "list"], capture_output=True, text=True)
    assert r.returncode == 0 and "ex2-petc-0.3-18" in r.stdout


def test_review_findings_are_rejected_clearly(tmp_path):
    from hybrid_oc.scenarios import scenario_from_dict

    with pytest.raises(ScenarioError, match="integer node labels"):
        scenario_from_dict({"network": {"edges": [[0, 1.7], [1, 2]], "leaders": [0]}, "x0": [0, 1, 2]})
    with pytest.raises(ConfigError, match="divide the horizon"):
        hoc.simulate("ex1-setc-a1", engine="sampled", horizon=1.0, Ts=0.6)
    with pytest.raises(ConfigError, match="delta"):
        hoc.get_scenario("ex1-setc-a1").with_overrides(delta=True)
    with pytest.raises(ConfigError, match="a_min"):
        hoc.OrchestratedCoupling(a_min=5.0, a_max=1.0)
    with pytest.raises(ConfigError, match="edges"):
        hoc.Network(4, [(0, 1), (2, 3)], leaders=[0])


def test_cli_forwards_Ts_when_the_file_selects_the_sampled_engine(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(GOOD.replace('kind = "continuous"\nrtol = 1e-9', 'kind = "sampled"'))
    assert main(["run", str(p), "--Ts", "0.002", "--out", str(tmp_path / "o")]) == 0
    doc = json.loads((tmp_path / "o" / "result.json").read_text())
    assert doc["options"]["Ts"] == 0.002 and doc["metrics"]["Ts"] == 0.002


def test_a_minimal_scenario_file_takes_the_defaults_the_readme_lists(tmp_path):
    path = tmp_path / "minimal.toml"
    path.write_text('x0 = [0.5, -0.3, 0.8, -0.9]\n[network]\nedges = [[0, 1], [1, 2], [2, 3]]\nleaders = [0]\n')
    sc = hoc.load_scenario(path)
    assert (sc.name, sc.delta, sc.horizon, sc.engine, sc.trigger) == ("minimal", 0.05, 40.0, "continuous", None)
    assert sc.command == hoc.FilteredSquareWave(period=20.0, tau=0.25, amplitude=1.0)
    assert sc.coupling == hoc.OrchestratedCoupling() and (sc.coupling.a_min, sc.coupling.a_max) == (0.2, 3.0)
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert "`delta = 0.05`, `horizon = 40.0`" in readme and "`a_min = 0.2`, `a_max = 3`" in readme
