"""Sensitivity to x0 (hybrid_oc.sensitivity): metric spreads, predictability, I/O, CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import hybrid_oc as hoc
from hybrid_oc.sensitivity import (
    SAMPLED_TS,
    SensitivityResult,
    departure_time,
    main_sensitivity,
    run_sensitivity,
)


def _generic_x0(name: str, size: float = 1e-3, seed: int = 7) -> np.ndarray:
    """The paper's x0 moved off the delta lattice (no exact threshold ties)."""
    x0 = hoc.get_scenario(name).x0
    return x0 + size * np.random.default_rng(seed).uniform(-1.0, 1.0, x0.size)


def test_setc_a1_members_have_equal_event_counts():
    res = run_sensitivity("ex1-setc-a1", engine="exact", samples=4, horizon=10.0, horizons_perturb=(1e-6,))
    ev = res.distributions["x0"]["events"]
    assert ev["n"] == 4 and ev["spread"] == 0 and ev["min"] == ev["nominal"] == 87
    assert res.spread("rmse") < 1e-5
    assert res.nominal["conditioning"]["well_posed"] is True
    assert not res.failed
    # None of the x0 members departs from the nominal event sequence.
    assert res.distributions["x0"]["departure"]["departed"] == 0


def test_petc_0_3_18_from_the_paper_x0_shows_an_rmse_spread():
    res = run_sensitivity("ex1-petc-0.3-18", engine="exact", samples=5, horizons_perturb=())
    rmse = res.distributions["x0"]["rmse"]
    assert rmse["n"] == 5 and rmse["spread"] > 5e-3, rmse
    assert res.distributions["x0"]["events"]["spread"] > 0
    assert res.distributions["x0"]["departure"]["departed"] == 5
    assert res.nominal["conditioning"]["well_posed"] is False
    for key in ("nominal", "min", "max", "q05", "q50", "q95", "std"):
        assert rmse[key] is not None


def test_predictability_horizon_decreases_with_perturbation_size():
    res = run_sensitivity(
        "ex1-petc-0.3-18",
        engine="exact",
        samples=1,
        x0=_generic_x0("ex1-petc-0.3-18"),
        horizon=20.0,
        horizons_perturb=(1e-10, 1e-6, 1e-4, 1e-3),
        horizon_samples=1,
    )
    pred = res.predictability
    assert pred["sizes"] == [1e-10, 1e-6, 1e-4, 1e-3]
    med = np.asarray(pred["median"])
    assert np.all(np.diff(med) <= 0) and med[-1] < med[0]
    assert med[-1] < 1.0  # 1e-3 departs within the first second
    fit = pred["fit"]
    assert fit["slope"] is not None and fit["slope"] < 0 and fit["lambda"] > 0


def test_departure_time_counts_and_times():
    t = np.array([0.5, 1.0, 2.0, 3.0])
    i = np.array([0, 1, 0, 1])
    assert departure_time(t, i, t, i, 2, 1e-9, 5.0) == (5.0, True)
    assert departure_time(t, i, t[:3], i[:3], 2, 1e-9, 5.0) == (3.0, False)  # one event fewer
    shifted = t + np.array([0.0, 0.0, 1e-6, 0.0])
    assert departure_time(t, i, shifted, i, 2, 1e-7, 5.0) == (2.0, False)
    assert departure_time(t, i, shifted, i, 2, 1e-5, 5.0) == (5.0, True)
    assert departure_time(t, i, shifted, i, 2, 1e-7, 1.5) == (1.5, True)  # after t_end: ignored


def test_sampled_engine_varies_Ts():
    res = run_sensitivity("ex1-setc-a1", engine="sampled", samples=2, horizon=2.0, horizons_perturb=())
    fam = [m for m in res.members if m["family"] == "Ts"]
    assert [m["overrides"]["Ts"] for m in fam] == list(SAMPLED_TS)
    assert res.distributions["Ts"]["events"]["n"] == len(SAMPLED_TS)
    # each member ran at its own Ts: its metrics are those of that run (and differ)
    for m in fam:
        direct = hoc.simulate("ex1-setc-a1", engine="sampled", horizon=2.0, Ts=m["overrides"]["Ts"]).metrics()
        assert (m["metrics"]["rmse_exact"], m["metrics"]["effort_exact"]) == (direct.rmse_exact, direct.effort_exact)
    assert len({m["metrics"]["rmse_exact"] for m in fam}) == len(SAMPLED_TS)
    ties = [m for m in res.members if m["family"] == "variant:tie_reading"]
    assert [m["overrides"] for m in ties] == [{"tie_reading": "violate"}]


def test_failed_members_are_recorded_and_the_json_is_written(tmp_path):
    res = run_sensitivity(
        "ex1-setc-a1",
        engine="exact",
        samples=1,
        horizon=2.0,
        horizons_perturb=(),
        variants={"max_events": [3], "tie_tol": [-1.0]},
    )
    by_label = {m["label"]: m for m in res.members}
    assert by_label["max_events=3"]["termination"] == "event_budget_exhausted"
    assert "tie_tol" in by_label["tie_tol=-1.0"]["error"]
    assert len(res.failed) == 2
    path = res.save(tmp_path)
    doc = json.loads(path.read_text())
    assert {m["label"] for m in doc["members"]} >= {"max_events=3", "tie_tol=-1.0"}
    assert (tmp_path / "sensitivity_metrics.png").stat().st_size > 0
    assert (tmp_path / "predictability.png").stat().st_size > 0


def test_json_round_trip(tmp_path):
    res = run_sensitivity(
        "ex1-setc-a1",
        engine="exact",
        samples=2,
        horizon=3.0,
        horizons_perturb=(1e-8, 1e-3),
        horizon_samples=1,
    )
    path = res.save(tmp_path, figures=False)
    back = SensitivityResult.load(path)
    assert back.to_dict() == json.loads(path.read_text())
    assert back.distributions == json.loads(json.dumps(res.distributions))
    assert back.predictability["sizes"] == [1e-8, 1e-3]
    assert back.summary() == SensitivityResult.from_dict(back.to_dict()).summary()
    with pytest.raises(hoc.ConfigError, match="schema"):
        SensitivityResult.from_dict({"schema": "nope"})


def test_cli_writes_json_and_figures(tmp_path, capsys):
    out = tmp_path / "s"
    code = main_sensitivity(
        ["ex1-setc-a1", "--engine", "exact", "--samples", "2", "--horizon", "2", "--horizon-samples", "1",
         "--quiet", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    doc = json.loads((out / "sensitivity.json").read_text())
    assert doc["schema"] == "hybrid-oc-sensitivity/1" and doc["settings"]["samples"] == 2
    assert len(doc["predictability"]["sizes"]) == 6
    assert (out / "sensitivity_metrics.png").exists() and (out / "predictability.png").exists()
    assert "sensitivity   ex1-setc-a1" in capsys.readouterr().out


def test_python_m_entry_point_and_bad_input(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "hybrid_oc.sensitivity",
            "ex1-setc-a1",
            "--perturb",
            "-1",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "perturb" in proc.stderr


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"perturb": 0.0}, "perturb"),
        ({"samples": 0}, "samples"),
        ({"engine": "euler"}, "engine"),
        ({"horizons_perturb": (1e-6, -1.0)}, "horizons_perturb"),
        ({"workers": 0}, "workers"),
        ({"metrics": "some"}, "metrics"),
    ],
)
def test_bad_arguments_name_the_field(kwargs, field):
    with pytest.raises(hoc.ConfigError, match=field):
        run_sensitivity("ex1-setc-a1", horizon=1.0, **kwargs)


def test_process_pool_gives_the_serial_result():
    kw = {"engine": "exact", "samples": 3, "horizon": 5.0, "horizons_perturb": (1e-4,), "horizon_samples": 2}
    serial = run_sensitivity("ex1-petc-0.3-18", **kw)
    pooled = run_sensitivity("ex1-petc-0.3-18", workers=2, **kw)
    # the members really ran in the pool (a failing pool falls back to serial with a note)
    assert not any("process pool" in n for n in pooled.notes), pooled.notes
    assert [m["metrics"] for m in pooled.members] == [m["metrics"] for m in serial.members]
    assert pooled.predictability["median"] == serial.predictability["median"]
