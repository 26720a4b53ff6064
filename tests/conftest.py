"""Shared test settings: one BLAS thread, a per-session model cache, seeded RNG."""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator (reproducible random states)."""
    return np.random.default_rng(20261214)
