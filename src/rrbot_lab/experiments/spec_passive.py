"""Assignment 1's experiment, declared (light: the design lives in :mod:`.passive`)."""

from __future__ import annotations

import math

from .base import Experiment, Lazy
from .registry import register

__all__ = ["A1_PASSIVE", "X0_DEG"]

X0_DEG = (30.0, 45.0, 0.0, 0.0)  # deg, deg/s (DESIGN.md)

A1_PASSIVE = register(Experiment(
    id="a1-passive",
    title="Passive motion (u = 0)",
    assignment=1,
    kind="passive",
    x0=tuple(math.radians(v) for v in X0_DEG),
    duration=10.0,
    build=Lazy(f"{__package__}.passive", "build"),
    summary="The arm released from (30°, 45°) with zero torque: energy is conserved on the "
            "undamped model and decays on the damped robot.",
    # tight tolerances: the energy check measures the integrator (ode45 with RelTol 1e-10)
    model_options={"rtol": 1e-10, "atol": 1e-12},
))
