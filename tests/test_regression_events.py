"""Regression: the event tables of every Table 1-2 configuration under all three engines.

``tests/data/regression_events.npz`` holds the tables the engines produced before the
flow, the laws and the exact engine were restructured (written by
``python -m tests.data.make_regression_events``). A refactor must keep them. An intended
change of behaviour regenerates the file in the same commit and says why.

* **exact and sampled engines**: equal counts, equal nodes and jump indices, and times and
  broadcast values within 1e-12.
* **continuous engine**: its weights are now closed forms and only ``x`` is integrated
  (docs: ``hybrid_oc/engines/continuous.py``), so its step sequence, hence its rounding,
  differ from the stored run's: bit-level agreement is no longer the contract. The
  contract is agreement with today's engines to 1e-10 s:

  - the reference is the **stored exact table** (the closed form, within about 1e-12 s of
    the truth); the stored continuous table is itself up to 7e-10 s (Example 2 SETC
    ``a = 7``) and 9e-9 s (Example 1 PETC ``[0.3, 18]``) away from it, so against the
    stored continuous table the allowance is 1e-10 s plus that table's own deviation from
    the stored exact one at the same event (a triangle inequality: nothing looser than
    1e-10 s from the exact table is accepted);
  - **well-posed configurations** (:data:`FULL`): the whole table, equal nodes, jump
    indices and per-node counts, times within 1e-10 s, broadcast values within 1e-12;
  - **ill-posed configurations** (:data:`PREFIX`), whose event sequence past some point
    is decided by round-off: from the paper's ``x0`` on the ``delta`` lattice, Example 1
    SETC ``a = 5`` (a crossing tie: the per-node counts part), Example 1 PETC ``[0.3,
    18]`` (crossings 1e-12..1e-9 s apart; times part by up to 4e-2 s with equal counts),
    and Example 2 PETC ``[0.3, 18]`` (equal counts, but its event times drift through
    events with slopes down to 0.003: the same closed forms from the decimal rather than
    the binary inputs, ``hybrid_oc.engines.precise``, move them by 2.2e-10 s within 700
    events, so 1e-10 s is below what the data determine). These are compared only up to
    the prefix of :func:`well_posed_prefix`: the first event where two crossings of
    different nodes lie within 1e-9 s of each other, which includes every jump in which
    the tie rule (``tie_tol``/``guard_tol``, docs/readings.md "Ties and simultaneous
    events") merged two nodes, in the reference table or in the new one.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import hybrid_oc as hoc
from hybrid_oc.conditioning import separated_prefix

DATA = Path(__file__).parent / "data"
STORED = np.load(DATA / "regression_events.npz")
CONFIGS = [*hoc.TABLE1, *hoc.TABLE2]
ENGINES = ("continuous", "sampled", "exact")
#: Continuous-engine tolerance on event times against today's engines [s].
CONTINUOUS_TOL = 1e-10
#: Two crossings of different nodes closer than this [s] end the compared prefix.
TIE_GAP = 1e-9
FULL = ("ex1-setc-a1", "ex1-petc-0.2-3", "ex2-setc-a1", "ex2-setc-a7")
PREFIX = ("ex1-setc-a5", "ex1-petc-0.3-18", "ex2-petc-0.3-18")


def stored(name: str, engine: str) -> dict[str, np.ndarray]:
    key = f"{name}|{engine}|"
    return {f: STORED[key + f] for f in ("time", "node", "jump", "x")}


def well_posed_prefix(time: np.ndarray, node: np.ndarray, gap: float = TIE_GAP) -> int:
    """:func:`hybrid_oc.conditioning.separated_prefix` with this test's ``TIE_GAP``."""
    return separated_prefix(time, node, gap)


def test_well_posed_prefix_rule():
    t = np.array([0.1, 0.2, 0.3, 0.3 + 5e-10, 0.4, 0.4])
    assert well_posed_prefix(t, np.array([0, 1, 2, 3, 1, 1])) == 2  # near tie of nodes 2, 3
    assert well_posed_prefix(t[:3], np.array([0, 1, 2])) == 3
    assert well_posed_prefix(np.array([0.1, 0.5, 0.5]), np.array([0, 1, 2])) == 1  # merged jump
    assert well_posed_prefix(np.array([0.1, 0.1 + 5e-10]), np.array([1, 1])) == 2  # same node


@pytest.mark.parametrize("engine", ["sampled", "exact"])
@pytest.mark.parametrize("name", CONFIGS)
def test_event_table_unchanged(name: str, engine: str) -> None:
    arc = hoc.simulate(name, engine=engine)
    ev = arc.events
    ref = stored(name, engine)
    assert len(ev) == ref["time"].size
    np.testing.assert_array_equal(ev.node, ref["node"])
    np.testing.assert_array_equal(ev.jump, ref["jump"])
    np.testing.assert_allclose(ev.time, ref["time"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ev.x, ref["x"], rtol=0, atol=1e-12)


def test_every_configuration_is_classified():
    assert sorted((*FULL, *PREFIX)) == sorted(CONFIGS)


@pytest.mark.parametrize("name", CONFIGS)
def test_continuous_event_table_agrees_with_todays_engines(name: str) -> None:
    ev = hoc.simulate(name, engine="continuous").events
    exact, old = stored(name, "exact"), stored(name, "continuous")
    if name in FULL:
        k = len(ev)
        for ref in (exact, old):
            assert k == ref["time"].size
            np.testing.assert_array_equal(ev.node, ref["node"])
            np.testing.assert_array_equal(ev.jump, ref["jump"])
        np.testing.assert_allclose(ev.x, exact["x"], rtol=0, atol=1e-12)
    else:
        k = min(
            well_posed_prefix(exact["time"], exact["node"]),
            well_posed_prefix(old["time"], old["node"]),
            well_posed_prefix(ev.time, ev.node),
        )
        assert k >= 80, f"prefix of {k} events only"
        for ref in (exact, old):
            assert len(ev) >= k and ref["time"].size >= k
            np.testing.assert_array_equal(ev.node[:k], ref["node"][:k])
            np.testing.assert_array_equal(ev.jump[:k], ref["jump"][:k])
    dt_exact = np.abs(ev.time[:k] - exact["time"][:k])
    assert dt_exact.max() <= CONTINUOUS_TOL, f"max |dt| vs exact {dt_exact.max():.3e} s"
    own_error = np.abs(old["time"][:k] - exact["time"][:k])  # the stored continuous table's
    excess = np.abs(ev.time[:k] - old["time"][:k]) - own_error
    assert excess.max() <= CONTINUOUS_TOL, f"max |dt| vs stored continuous beyond its own error {excess.max():.3e} s"


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("name", CONFIGS)
def test_metrics_unchanged(name: str, engine: str) -> None:
    stored_metrics = json.loads((DATA / "regression_metrics.json").read_text())[f"{name}|{engine}"]
    arc = hoc.simulate(name, engine=engine)
    if engine == "continuous" and name in PREFIX:
        n = arc.network.n
        if not np.array_equal(arc.counts(), np.bincount(stored(name, engine)["node"], minlength=n)):
            # ill posed: past a round-off-decided tie this run took another (valid)
            # branch; up to it the metrics are those of the exact engine
            ex = stored(name, "exact")
            k = min(well_posed_prefix(ex["time"], ex["node"]), well_posed_prefix(arc.events.time, arc.events.node))
            assert k >= 80, f"prefix of {k} events only"
            h = 0.5 * float(ex["time"][k - 1] + ex["time"][k])
            got = hoc.simulate(name, engine="continuous", horizon=h).metrics().to_dict()
            ref = hoc.simulate(name, engine="exact", horizon=h).metrics().to_dict()
            assert got["events"] == ref["events"] == k and got["events_per_node"] == ref["events_per_node"]
            for key in ("rmse", "effort", "peak_u", "rmse_exact", "effort_exact"):
                assert got[key] == pytest.approx(ref[key], rel=1e-7), key
            return
    got = arc.metrics().to_dict()
    for key, value in stored_metrics.items():
        if isinstance(value, float):
            assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
        else:
            assert got[key] == value, key
