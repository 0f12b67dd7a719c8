"""Verification of hybrid-oc arcs against the paper's Theorems 1 and 2.

Modules (each importable on its own; ``analysis`` imports ``hybrid_oc``, never the
reverse):

* :mod:`analysis.matrices` - ``F(G) = L + K D`` and ``F'`` from the weight rates;
* :mod:`analysis.spectrum` - spectrum along an arc, Gershgorin / Collatz-Wielandt
  bounds, the M-matrix certificate, the sample grid;
* :mod:`analysis.box` - the weight box ``[lo, hi]``, its vertices and worst corners;
* :mod:`analysis.certificate` - the weighted max-norm certificate (no slow variation)
  and its ultimate bound on ``e = x - c 1``;
* :mod:`analysis.gao` - Gao's Theorem 2 conditions i-iii, both readings of
  ``beta1, beta2``, on the arc and a priori on the box;
* :mod:`analysis.zeno` - inter-event times against ``delta / xi_i``, accumulation tests;
* :mod:`analysis.symbolic` - sympy checks of the paper's algebra;
* :mod:`analysis.verify` - :func:`verify_arc` and :func:`main_verify` (``hybrid-oc verify``).

The names below are loaded on first use, so ``import analysis`` stays cheap (sympy and
matplotlib are imported only by the modules that need them).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "ConditionCheck",
    "GaoBox",
    "GaoReport",
    "MaxNormCertificate",
    "SpectrumTrace",
    "UltimateBound",
    "VerifyReport",
    "ZenoReport",
    "check_error_dynamics",
    "closed_loop_dense",
    "gao_box",
    "gao_conditions",
    "main_verify",
    "maxnorm_certificate",
    "mmatrix_certificate",
    "spectrum_along",
    "ultimate_bound",
    "verify_arc",
    "zeno_report",
]

_WHERE = {
    "ConditionCheck": "analysis._results",
    "GaoBox": "analysis.gao",
    "GaoReport": "analysis.gao",
    "MaxNormCertificate": "analysis.certificate",
    "SpectrumTrace": "analysis.spectrum",
    "UltimateBound": "analysis.certificate",
    "VerifyReport": "analysis.verify",
    "ZenoReport": "analysis.zeno",
    "check_error_dynamics": "analysis.symbolic",
    "closed_loop_dense": "analysis.matrices",
    "gao_box": "analysis.gao",
    "gao_conditions": "analysis.gao",
    "main_verify": "analysis.verify",
    "maxnorm_certificate": "analysis.certificate",
    "mmatrix_certificate": "analysis.spectrum",
    "spectrum_along": "analysis.spectrum",
    "ultimate_bound": "analysis.certificate",
    "verify_arc": "analysis.verify",
    "zeno_report": "analysis.zeno",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'analysis' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
