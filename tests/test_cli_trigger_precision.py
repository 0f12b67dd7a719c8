"""CLI: `--engine exact --precision N` runs the certified high-precision engine; `--trigger`
selects the broadcast rule and engines refuse rules they do not run (never a silent fallback)."""

from __future__ import annotations

import json

import pytest

import hybrid_oc as hoc
from hybrid_oc.cli import main


def test_precision_runs_the_precise_engine(tmp_path):
    rc = main(["run", "ex1-setc-a1", "--engine", "exact", "--precision", "30", "--horizon", "3",
               "--no-plot", "--out", str(tmp_path)])  # fmt: skip
    assert rc == 0
    doc = json.loads((tmp_path / "result.json").read_text())
    assert doc["engine"] == "precise" and doc["options"]["digits"] == 30
    double = hoc.simulate("ex1-setc-a1", engine="exact", horizon=3.0)
    assert doc["metrics"]["events"] == len(double.events)


def test_precision_needs_the_exact_engine(tmp_path, capsys):
    rc = main(["run", "ex1-setc-a1", "--engine", "sampled", "--precision", "30", "--out", str(tmp_path)])
    assert rc == 2 and "--precision" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "rule"),
    [
        (["--trigger", "relative", "--sigma", "0.3"], {"kind": "relative", "sigma": 0.3, "floor": 0.0}),
        (["--trigger", "relative", "--sigma", "0.2", "--floor", "0.01"], {"kind": "relative", "sigma": 0.2, "floor": 0.01}),
        (["--trigger", "exponential", "--c0", "0.01", "--c1", "0.1", "--alpha", "0.5"],
         {"kind": "exponential", "c0": 0.01, "c1": 0.1, "alpha": 0.5}),
        (["--trigger", "dynamic", "--sigma", "0.3", "--theta", "2", "--beta", "0.5", "--delta-eta", "0.4", "--eta0", "0.002"],
         {"kind": "dynamic", "base": {"kind": "relative", "sigma": 0.3, "floor": 0.0}, "theta": 2.0, "beta": 0.5,
          "delta_eta": 0.4, "eta0": 0.002}),
    ],
    ids=["relative", "relative-floor", "exponential", "dynamic"],
)
def test_trigger_flags_build_the_rule(argv, rule, tmp_path):
    """Every flag reaches the rule the run used (result.json), with its value."""
    rc = main(["run", "ex1-setc-a1", "--engine", "continuous", *argv, "--horizon", "0.5", "--no-plot", "--quiet",
               "--out", str(tmp_path)])  # fmt: skip
    assert rc == 0
    doc = json.loads((tmp_path / "result.json").read_text())
    assert doc["scenario"]["trigger"] == rule


def test_bad_trigger_parameters_name_the_field(tmp_path, capsys):
    assert main(["run", "ex1-setc-a1", "--trigger", "relative", "--sigma", "1.5", "--out", str(tmp_path)]) == 2
    assert "sigma" in capsys.readouterr().err


def test_constant_trigger_is_the_paper_rule():
    sc = hoc.get_scenario("ex1-setc-a1").with_overrides(trigger="constant", horizon=2.0)
    assert sc.automaton().constant_trigger
    a = hoc.simulate(sc, engine="exact")
    b = hoc.simulate("ex1-setc-a1", engine="exact", horizon=2.0)
    assert (a.events.time == b.events.time).all()


def test_scenario_file_trigger_table(tmp_path):
    text = (hoc.scenarios.Path(__file__).parents[1] / "examples" / "ring5_petc.toml").read_text()
    path = tmp_path / "ring.toml"
    path.write_text(text + '\n[trigger]\nkind = "exponential"\nc0 = 0.02\nc1 = 0.1\nalpha = 0.5\n')
    sc = hoc.load_scenario(path)
    assert sc.trigger.to_dict() == {"kind": "exponential", "c0": 0.02, "c1": 0.1, "alpha": 0.5}
    bad = tmp_path / "bad.toml"
    bad.write_text(text + '\n[trigger]\nkind = "magic"\n')
    with pytest.raises(hoc.ConfigError, match="trigger"):
        hoc.load_scenario(bad)
