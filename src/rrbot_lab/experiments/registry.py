"""The registry of experiments: each assignment group's spec module registers its experiments.

The spec modules (``spec_passive``, ``spec_stabilization``, ``spec_tracking``) are
light (no NumPy, SciPy or SymPy): listing the experiments or building the
``rrbot`` parser loads only them; the designs load when an experiment runs.
"""

from __future__ import annotations

import importlib

from ..errors import ExperimentNotFound
from .base import Experiment

__all__ = ["ExperimentNotFound", "all_experiments", "get", "register"]

#: modules that declare experiments, imported on first use, in course order
_MODULES = ("spec_passive", "spec_stabilization", "spec_tracking")
_REGISTRY: dict[str, Experiment] = {}
_loaded = False


def register(exp: Experiment) -> Experiment:
    """Add an experiment (ids are unique)."""
    if exp.id in _REGISTRY and _REGISTRY[exp.id] is not exp:
        raise ValueError(f"experiment {exp.id!r} registered twice")
    _REGISTRY[exp.id] = exp
    return exp


def _load() -> None:
    global _loaded
    if _loaded:
        return
    for mod in _MODULES:
        importlib.import_module(f"{__package__}.{mod}")
    _loaded = True


def all_experiments() -> list[Experiment]:
    """Every experiment, in course order."""
    _load()
    return sorted(_REGISTRY.values(), key=lambda e: (e.assignment, list(_REGISTRY).index(e.id)))


def get(exp_id: str) -> Experiment:
    """The experiment called ``exp_id``; a one-line error lists the valid ids."""
    _load()
    try:
        return _REGISTRY[exp_id]
    except KeyError:
        valid = ", ".join(e.id for e in all_experiments())
        raise ExperimentNotFound(f"unknown experiment {exp_id!r}; valid: {valid}") from None
