"""Assignment 1: the passive robot (u = 0) from (30°, 45°, 0, 0) for 10 s.

On the undamped ``course`` model the total energy T + V is a constant of the
motion (Lagrangian mechanics: no dissipation, no input), so its drift
measures the integrator; with damping (``gazebo`` set, physics robot) it
must decrease monotonically, dE/dt = −q̇ᵀ D q̇ ≤ 0. The experiment itself is
declared in :mod:`.spec_passive`.
"""

from __future__ import annotations

from ..control.base import ZeroController
from .spec_passive import A1_PASSIVE, X0_DEG

__all__ = ["A1_PASSIVE", "X0_DEG", "build"]


def build(params, options):
    """a1-passive: u = 0."""
    return ZeroController(), {"u": [0.0, 0.0]}
