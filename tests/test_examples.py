"""The example files in examples/ run as documented (shortened horizons)."""

from pathlib import Path

import hybrid_oc as hoc
from hybrid_oc.sweep import load_spec, run_sweep

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_ring_scenario_file_runs():
    sc = hoc.load_scenario(EXAMPLES / "ring5_petc.toml")
    assert sc.network.n == 5 and sc.network.leaders == (0,)
    arc = hoc.simulate(sc, horizon=2.0)
    assert arc.success and len(arc.events) > 0


def test_sweep_spec_runs(tmp_path):
    spec = load_spec(EXAMPLES / "sweep_setc_gain.toml")
    assert len(spec.runs) == 6
    res = run_sweep(spec, tmp_path / "gain.csv", max_workers=1, progress=False)
    assert res.failed == 0 and len(res.rows) == 6
