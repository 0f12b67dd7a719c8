"""Shared pytest configuration: a deterministic hypothesis profile for CI."""

import os

# Small dense matrices (4x4 expm, eigvals) run 100x slower with multithreaded OpenBLAS on
# a loaded 2-core machine; the library's hot paths are single-threaded anyway.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
