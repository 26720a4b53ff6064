"""The model backend: the plant and the controller's own state in one ODE (like ``ode45``).

The state integrated is ``[x, z]``: the robot's x (4,) and the controller's
internal state z (observer x̂, adaptive α̂ …). At every trial point the
controller's *pure* ``output`` and ``derivative`` are called; nothing is
mutated, so rejected trial steps are harmless.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..control.base import Controller, ZeroController
from ..model.numeric import RobotModel
from ..params import RobotParams
from .ode import dopri45
from .result import SimResult

__all__ = ["DIVERGENCE_LIMIT", "simulate_model"]

#: |state| beyond this (rad, rad/s) means the run diverged: stop, do not fill disk with NaN
DIVERGENCE_LIMIT = 1e4


def _measure(controller: Controller, x: np.ndarray) -> np.ndarray:
    return x[:2] if controller.measures == "positions" else x


def simulate_model(
    controller: Controller,
    *,
    params: RobotParams | str = "course",
    x0,
    duration: float,
    sample_dt: float = 0.01,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_step: float = 0.01,
    torque_limit: tuple[float, float] | None = None,
    reference: Callable[[float], tuple] | None = None,
    progress: Callable[[float], None] | None = None,
    use_compiled: bool = True,
) -> SimResult:
    """Simulate the model ``M q̈ + C q̇ + g + D q̇ = u`` under ``controller``.

    Parameters
    ----------
    controller : Controller
        Run through its pure ``output``/``derivative``; its ``state`` is reset.
    params : RobotParams or str
        The plant's parameter set.
    x0 : array_like, shape (4,)
        Initial state (rad, rad/s).
    duration : float
        Simulated time, s.
    sample_dt : float
        Output sampling period, s.
    rtol, atol, max_step : float
        Integrator settings (Dormand–Prince 5(4), the method of ``ode45``).
        ``max_step`` keeps the solver from stepping over fast transients.
    torque_limit : (float, float), optional
        If given, torques are clipped to ±limit (``--saturate``); else unclipped.
    reference : callable, optional
        ``reference(t) -> (q_d, dq_d, ddq_d)`` logged as signals ``q_d``, ``dq_d``.
    progress : callable, optional
        Called with the fraction done (0…1) after accepted steps.
    use_compiled : bool
        For the passive robot (``ZeroController``), use the compiled kernel
        (:mod:`rrbot_lab.model.ckernel`) when a C compiler is available.

    Returns
    -------
    SimResult
        ``status`` says why a run stopped early (divergence).
    """
    model = RobotModel(params)
    accel = model.accel_scalar
    controller.reset()
    z0 = np.asarray(controller.state, dtype=float)
    nz = z0.size
    lim = None if torque_limit is None else (float(torque_limit[0]), float(torque_limit[1]))
    needs_acc = controller.needs_acceleration

    def torque(t: float, y: np.ndarray, z: np.ndarray) -> tuple[float, float]:
        u = controller.output(t, y, z)
        u1, u2 = float(u[0]), float(u[1])
        if lim is not None:
            u1 = min(max(u1, -lim[0]), lim[0])
            u2 = min(max(u2, -lim[1]), lim[1])
        return u1, u2

    def _rhs(t: float, s: list[float]) -> list[float]:
        q1, q2, dq1, dq2 = s[0], s[1], s[2], s[3]
        y = _measure(controller, np.array(s[:4]))
        z = np.array(s[4:]) if nz else z0
        u1, u2 = torque(t, y, z)
        a1, a2 = accel(q1, q2, dq1, dq2, u1, u2)
        if not nz:
            return [dq1, dq2, a1, a2]
        zd = controller.derivative(t, y, z, np.array([u1, u2]),
                                   np.array([a1, a2]) if needs_acc else None)
        return [dq1, dq2, a1, a2, *np.asarray(zd, dtype=float).tolist()]

    passive = isinstance(controller, ZeroController) and \
        type(controller).output is ZeroController.output and lim is None
    if passive:
        # passive robot: no controller in the loop, the generated dynamics alone
        def rhs(t: float, s: list[float]) -> list[float]:
            a1, a2 = accel(s[0], s[1], s[2], s[3], 0.0, 0.0)
            return [s[2], s[3], a1, a2]
    else:
        rhs = _rhs

    n_samples = int(round(duration / sample_dt)) + 1
    t_eval = [i * sample_dt for i in range(n_samples)]
    next_report = [0.0]

    def stop(t: float, s: list[float]) -> str | None:
        if progress is not None and t >= next_report[0]:
            progress(min(1.0, t / duration))
            next_report[0] = t + duration / 50
        for v in s[:4]:
            if not math.isfinite(v) or abs(v) > DIVERGENCE_LIMIT:
                return f"diverged at t={t:.3f} s (|state| > {DIVERGENCE_LIMIT:g})"
        return None

    s0 = [*np.asarray(x0, dtype=float).tolist(), *z0.tolist()]
    compiled = None
    if passive and use_compiled:
        # no controller in the loop: the compiled kernel (same method, same expressions)
        from ..model.ckernel import integrate_constant_torque

        compiled = integrate_constant_torque(model._p, (0.0, 0.0), s0, np.array(t_eval),
                                             rtol=rtol, atol=atol, max_step=max_step,
                                             limit=DIVERGENCE_LIMIT)
    if compiled is not None:
        t, S, status, stats = compiled
    else:
        sol = dopri45(rhs, (0.0, duration), s0, t_eval, rtol=rtol, atol=atol,
                      max_step=max_step, stop=stop)
        t, status = np.array(sol.t), sol.status
        S = np.array(sol.y).reshape(len(t), 4 + nz)
        stats = {"n_steps": sol.n_steps, "n_rejected": sol.n_rejected, "n_evals": sol.n_evals}
    if progress is not None:
        progress(1.0)
    X, Z = S[:, :4], S[:, 4:]
    U = np.zeros((len(t), 2)) if passive else np.array(
        [torque(ti, _measure(controller, xi), zi if nz else z0)
         for ti, xi, zi in zip(t, X, Z, strict=True)])
    signals: dict[str, np.ndarray] = {}
    if nz:
        signals["z"] = Z
    if reference is not None:
        refs = [reference(ti) for ti in t]
        signals["q_d"] = np.array([r[0] for r in refs])
        signals["dq_d"] = np.array([r[1] for r in refs])
    logged = [controller.signals(ti, _measure(controller, xi), zi if nz else z0)
              for ti, xi, zi in zip(t, X, Z, strict=True)]
    for key in logged[0] if logged else {}:
        signals[key] = np.array([e[key] for e in logged])
    return SimResult(t=t, x=X, u=U.reshape(len(t), 2), backend="model", plant=model.params.name,
                     signals=signals, status=status,
                     meta={**stats, "rtol": rtol, "atol": atol,
                           "integrator": "dp45-c" if compiled is not None else "dp45"})
