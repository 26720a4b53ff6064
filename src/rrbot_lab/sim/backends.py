"""One entry point for every backend: the same controller, the same result type.

* ``model``: the ODE model (Dormand–Prince 5(4), like ``ode45``), plant = ``params``;
* ``physics``: the MuJoCo robot loaded from the URDF, sampled at ``rate_hz``;
* ``ros``: the MuJoCo robot behind a real ROS 1 node, the controller in its own
  ROS node process.
"""

from __future__ import annotations

from collections.abc import Callable

from ..control.base import Controller
from ..params import RobotParams
from .result import SimResult

__all__ = ["BACKENDS", "BackendError", "simulate"]

BACKENDS = ("model", "physics", "ros")


class BackendError(ValueError):
    """An unknown backend or a backend that cannot run here (one line)."""


def simulate(
    backend: str,
    controller: Controller,
    *,
    params: RobotParams | str,
    x0,
    duration: float,
    reference: Callable | None = None,
    progress: Callable[[float], None] | None = None,
    rate_hz: float = 50.0,
    torque_limit: tuple[float, float] | None = None,
    noise_std: float = 0.0,
    seed: int = 0,
    **options,
) -> SimResult:
    """Run ``controller`` on ``backend`` from ``x0`` for ``duration`` seconds.

    ``params`` is the model backend's plant; the physics and ROS robots are
    always the URDF. ``rate_hz`` is the sampled backends' joint-state (and
    control) rate. ``torque_limit`` clips torques (``--saturate``).
    """
    if backend == "model":
        from .model_backend import simulate_model

        return simulate_model(controller, params=params, x0=x0, duration=duration,
                              reference=reference, progress=progress,
                              torque_limit=torque_limit, **options)
    if backend == "physics":
        from .physics import simulate_physics

        return simulate_physics(controller, x0=x0, duration=duration, rate_hz=rate_hz,
                                reference=reference, progress=progress,
                                torque_limit=torque_limit, noise_std=noise_std, seed=seed,
                                **options)
    if backend == "ros":
        try:
            from ..ros.backend import simulate_ros
        except ImportError as exc:
            raise BackendError(f"backend 'ros' needs ROS 1 (rospy) installed: {exc}") from None
        return simulate_ros(controller, x0=x0, duration=duration, rate_hz=rate_hz,
                            reference=reference, progress=progress, torque_limit=torque_limit,
                            noise_std=noise_std, seed=seed, **options)
    raise BackendError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
