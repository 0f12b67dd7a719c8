"""Every analysis module shows at least one docstring example, and they all pass (the
default run also collects them through ``--doctest-modules``; this names the module
that has none)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "analysis._results",
    "analysis.box",
    "analysis.certificate",
    "analysis.gao",
    "analysis.matrices",
    "analysis.spectrum",
    "analysis.symbolic",
    "analysis.zeno",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 0, f"{name} has no docstring example"
    assert res.failed == 0


def test_public_api_listed():
    import analysis

    for name in analysis.__all__:
        assert getattr(analysis, name) is not None
    for name in [*MODULES, "analysis.verify", "analysis.plots"]:
        mod = importlib.import_module(name)
        for sym in mod.__all__:
            assert hasattr(mod, sym), (name, sym)
