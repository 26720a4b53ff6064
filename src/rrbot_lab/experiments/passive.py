"""Assignment 1: the passive robot (u = 0) from (30°, 45°, 0, 0) for 10 s.

On the undamped ``course`` model the total energy T + V is a constant of the
motion (Lagrangian mechanics: no dissipation, no input), so its drift
measures the integrator; with damping (``gazebo`` set, physics robot) it
must decrease monotonically, dE/dt = −q̇ᵀ D q̇ ≤ 0.
"""

from __future__ import annotations

import numpy as np

from ..control.base import ZeroController
from .base import Experiment
from .registry import register

X0_DEG = (30.0, 45.0, 0.0, 0.0)


def _build(params, options):
    return ZeroController(), {"u": [0.0, 0.0]}


A1_PASSIVE = register(Experiment(
    id="a1-passive",
    title="Passive motion (u = 0)",
    assignment=1,
    kind="passive",
    x0=tuple(np.radians(X0_DEG).tolist()),
    duration=10.0,
    build=_build,
    summary="The arm released from (30°, 45°) with zero torque: energy is conserved on the "
            "undamped model and decays on the damped robot.",
    # tight tolerances: the energy check measures the integrator (ode45 with RelTol 1e-10)
    model_options={"rtol": 1e-10, "atol": 1e-12},
))
