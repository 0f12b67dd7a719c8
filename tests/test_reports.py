"""The reproduction pipeline at toy size: files, sections, and numbers that match the API.

``reports.reproduce`` with ``Config.toy_config`` (1 s horizons, sampled engine, tiny grids)
into a temporary directory; the markdown's table cells are compared with
:func:`hybrid_oc.simulate` + :meth:`HybridArc.metrics` run here independently.
"""

from __future__ import annotations

import json
import re
from dataclasses import replace

import pytest

import hybrid_oc as hoc
from reports import checks
from reports.reproduce import CONFIGS, PAPER, Config, evaluate_claims, reproduce, verdict

SECTIONS = [
    "## Set-up, and what is reconstructed",
    "## Table 1 (Example 1) and Table 2 (Example 2)",
    "## Figures",
    "## The paper's claims",
    "## Robustness over reconstructions",
    "## Fair comparison: trade-off fronts",
    "## Tuning advice (footnotes)",
    "## Reproducing",
]


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    out = tmp_path_factory.mktemp("reports")
    cfg = replace(Config.toy_config(out), progress=False, verify=False)
    res = reproduce(cfg)
    return cfg, out, res, (out / "paper_reproduction.md").read_text()


def test_files_and_sections_exist(toy):
    cfg, out, _, md = toy
    for name in CONFIGS:
        assert (out / "figures" / f"{name}.png").stat().st_size > 10_000
    for f in ("pareto_ex1.png", "pareto_ex2.png", "tuning.png", "robustness.png"):
        assert (out / "figures" / f).stat().st_size > 10_000
    for s in SECTIONS:
        assert s in md, s
    assert "Reconstructed by this project" in md and "TOY RUN" in md
    data = json.loads((out / "paper_reproduction.json").read_text())
    assert set(data["tables"]) == set(cfg.engines)
    assert json.loads((out / "run_info.json").read_text())["wall_time_s"]["total"] > 0


def _section(md: str, start: str, end: str) -> str:
    return md[md.index(start) : md.index(end, md.index(start))]


def test_table_numbers_match_the_api(toy):
    cfg, _, _, md = toy
    tables = _section(md, "## Table 1", "## Figures")
    api_rows = {}
    for name in CONFIGS:
        arc = hoc.simulate(name, engine="sampled", horizon=cfg.horizon)
        m = arc.metrics(cfg.Ts)
        api_rows[name] = {**m.to_dict(), "x.u_tv": checks.u_variation(arc, cfg.Ts)}
        p = PAPER[name]
        assert f"{m.rmse:.4f} ({p['rmse']:.4f})" in tables, name
        assert f"{m.effort:.4f} ({p['effort']:.4f})" in tables, name
        assert f"{m.events} ({p['events']})" in tables, name
        assert ", ".join(str(v) for v in m.events_per_node) in tables, name
        assert f"{m.peak_u:.3f}" in tables, name
    # Claims 1-4: the verdict column agrees with the claims evaluated on the API's numbers.
    claims = _section(md, "## The paper's claims", "Claim 5 and 6 details")
    for k, parts in evaluate_claims(api_rows).items():
        line = next(ln for ln in claims.splitlines() if ln.startswith(f"| {k} |"))
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        assert cells[-2].startswith(verdict(parts)), (k, cells[-2])
        for part in parts:
            assert part.ours.replace("|", "\\|") in line


def test_markdown_is_deterministic(toy, tmp_path):
    """A second run from the cached sweep tables writes the same markdown."""
    cfg, out, _, md = toy
    again = reproduce(replace(cfg, out=out))
    assert (out / "paper_reproduction.md").read_text() == md
    assert again["fractions"].keys() == toy[2]["fractions"].keys()
