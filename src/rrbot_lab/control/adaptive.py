"""Adaptive inverse dynamics (assignment 6).

Control law (Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*,
ch. "Nonlinear and multivariable control", adaptive inverse dynamics)::

    a = q̈_d − K ξ,                 u = M̂ a + Ĉ q̇ + ĝ [+ D q̇] = Y(q, q̇, a) α̂ [+ D q̇],

with the estimate α̂ ∈ R⁵ of the base parameters α = [a, b, d, m1 r1 + m2 l1,
m2 r2] (DESIGN.md). With Y(q, q̇, q̈) α = M q̈ + C q̇ + g the closed loop is

    q̈ = a + Φ α̃,   Φ = M̂⁻¹ Y(q, q̇, q̈),   α̃ = α̂ − α,
    ξ' = A_cl ξ + B Φ α̃,

and the update law α̂' = −Γ⁻¹ Φᵀ BᵀPξ (P from A_clᵀ P + P A_cl = −Q) makes
V = ξᵀPξ + α̃ᵀΓα̃ non-increasing, V' = −ξᵀQξ ≤ 0: ξ → 0 (Barbalat), α̂
bounded (not necessarily → α).

Implementation notes

* **M̂ from the symbolic model.** M̂(q) is never typed: M(q, α) is the
  q̈-part of Y(q, q̇, q̈) α (Y is affine in q̈), derived symbolically from the
  regressor and generated (``model/symbolic.py``, ``M_alpha``), so
  M̂(q) = M(q, α̂). :func:`inertia_from_regressor` rebuilds it from the
  regressor's columns, Y(q, q̇, e_j) α̂ − Y(q, q̇, 0) α̂ (a second route, tested).
* **Keeping M̂ positive definite.** The derivation also gives M̂22 and
  det M̂(q) = det0(α̂) − det2(α̂) cos²θ2 (generated ``pd_terms``; for this arm
  M̂22 = d, det0 = d (a − d), det2 = b², ``docs/references.md#alpha``), so M̂
  is positive definite for every θ2 iff M̂22 > 0 and det0 > det2. The estimate
  is kept in the *convex* set S = {f(α̂) ≤ 0}, f = √det2 + δ − √det0
  = |b| + δ − √(d (a − d)) (the geometric mean √(d (a − d)) is concave, so f is
  convex); on S, det M̂ ≥ δ (2|b| + δ) ≥ δ² > 0. Inside S the law is
  untouched; on its boundary, the component of α̂' that points out of S is
  removed (gradient projection with the Γ metric, ∇f from the generated
  gradients of det0 and det2; Ioannou & Sun, *Robust Adaptive Control*, 1996,
  "projection", ``docs/references.md#ioannou-sun``), which
  keeps V' ≤ −ξᵀQξ whenever α ∈ S (true for the course, gazebo and
  nominal sets with the default δ = 0.02: their margins are 0.157, 0.156 and
  0.118). On sampled backends a step that still lands outside S (a finite
  step) is pulled back along the segment to α̂(0), an interior point
  (radial projection onto the convex set). In the default runs the
  projection never acts (signal ``pd_margin`` stays > 0).
* **q̈ on the physics robot.** The law needs q̈. The model backend passes the
  exact q̈ to :meth:`derivative`. The physics robot (and ROS) measure q and
  q̇ only, at 50 Hz, and call :meth:`advance` (no q̈ given); the
  controller then *estimates* q̈ from the velocities it was given: at sample
  k, ``(q̇_k − q̇_{k−1}) / Δt`` is the mean acceleration over the last
  interval (exactly, for noise-free velocities), optionally low-passed
  (first order, time constant ``accel_filter_tau``), and the update law is
  integrated over that *past* interval with the interval-midpoint state
  (q, q̇ and ξ averaged over its two ends): adaptation runs one sample
  (20 ms) behind, consistently in time, instead of pairing a 10 ms-old
  acceleration with the present state. The simulator's acceleration is
  never read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.codegen import generated
from ..model.numeric import RobotModel
from ..params import RobotParams, get_params
from .base import rk4_advance
from .batched import ControllerBatch, stack_params, vectorized_model
from .computed_torque import (
    DEFAULT_POLES,
    OuterLoopDesign,
    TrackingBatch,
    TrackingDesignError,
    _Tracking,
    lyapunov_P,
    outer_loop,
)
from .trajectory import CubicTrajectory

__all__ = [
    "DEFAULT_ALPHA0_SCALE",
    "DEFAULT_DELTA",
    "DEFAULT_GAMMA",
    "DEFAULT_Q_ADAPTIVE",
    "AdaptiveDesign",
    "AdaptiveInverseDynamics",
    "adaptive_design",
    "inertia_from_regressor",
    "pd_margin",
    "project_alpha",
]

#: α̂(0) = 0.75 α (DESIGN.md: the nominal 25 % underestimate)
DEFAULT_ALPHA0_SCALE = 0.75
#: diagonal of Γ in V = ξᵀPξ + α̃ᵀΓα̃ (the law uses Γ⁻¹; experiments/tracking.py explains 100)
DEFAULT_GAMMA = (100.0, 100.0, 100.0, 100.0, 100.0)
#: diagonal of the Lyapunov weight Q of the adaptive law, on ξ = [e1, e2, ė1, ė2]
DEFAULT_Q_ADAPTIVE = (100.0, 100.0, 1.0, 1.0)
#: margin δ of the positive-definiteness set S (kg·m²: √(d(a−d)) − |b| ≥ δ)
DEFAULT_DELTA = 0.02


# ----- M̂ and the set S ----------------------------------------------------------------------
def pd_margin(alpha_hat, *, delta: float = DEFAULT_DELTA) -> float:
    """−f(α̂) = √det0 − √det2 − δ = √(d (a − d)) − |b| − δ (kg·m²).

    Parameters
    ----------
    alpha_hat : array_like, shape (5,)
        An estimate α̂ of the base parameters.
    delta : float
        Margin δ of the set S, kg·m².

    Returns
    -------
    float
        ≥ 0 inside S (M̂(q) positive definite for every q, det M̂ ≥ δ²); √det0 counts
        as 0 where M̂22 ≤ 0 or det0 ≤ 0 (no q makes M̂ positive definite there).
    """
    m22, det0, det2 = generated().pd_terms(tuple(float(v) for v in alpha_hat))
    root0 = math.sqrt(det0) if (m22 > 0.0 and det0 > 0.0) else 0.0
    return root0 - math.sqrt(det2) - delta


def _grad_f(a: float, b: float, d: float) -> tuple[float, float, float]:
    """∇f of f = √det2 + δ − √det0 with respect to (a, b, d) = α̂[:3] (inside its domain).

    M̂, hence f, depends on no other component of α̂ (the generated gradients of
    det0 and det2 vanish in α̂4, α̂5). At b = 0 the |b| term contributes 0 (a
    subgradient).
    """
    g = generated().pd_terms_grad((a, b, d, 0.0, 0.0))
    _, det0, det2 = generated().pd_terms((a, b, d, 0.0, 0.0))
    k0 = 0.5 / math.sqrt(max(det0, 1e-300))
    k2 = 0.5 / math.sqrt(det2) if det2 > 0.0 else 0.0
    return tuple(k2 * g[5 + i] - k0 * g[i] for i in range(3))


def project_alpha(alpha_hat, interior, *, delta: float = DEFAULT_DELTA,
                  iterations: int = 40) -> np.ndarray:
    """α̂ if it lies in S, else the point of S on the segment from ``interior`` to α̂.

    S is convex and ``interior`` (α̂(0)) lies inside it, so the segment crosses
    the boundary once; bisection finds the crossing to 2⁻⁴⁰ of the segment.

    Parameters
    ----------
    alpha_hat, interior : array_like, shape (5,)
        The estimate and a point of S.
    delta : float
        Margin δ of S, kg·m².
    iterations : int
        Bisection steps.

    Returns
    -------
    ndarray, shape (5,)
        A point of S (a copy of α̂ when α̂ is in S).

    Raises
    ------
    TrackingDesignError
        If ``interior`` is not in S.
    """
    ah = np.asarray(alpha_hat, dtype=float)
    if pd_margin(ah, delta=delta) >= 0.0:
        return ah.copy()
    a0 = np.asarray(interior, dtype=float)
    if pd_margin(a0, delta=delta) < 0.0:
        raise TrackingDesignError("the interior point of the projection is outside S")
    lo, hi = 0.0, 1.0  # fraction of the way from a0 to ah: lo inside, hi outside
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if pd_margin(a0 + mid * (ah - a0), delta=delta) >= 0.0:
            lo = mid
        else:
            hi = mid
    return a0 + lo * (ah - a0)


def inertia_from_regressor(model: RobotModel, q, alpha_hat) -> np.ndarray:
    """M̂(q) = M(q, α̂), shape (2, 2), rebuilt from the regressor's q̈-columns.

    Column j is (Y(q, 0, e_j) − Y(q, 0, 0)) α̂ (Y is affine in q̈): the second route
    to M(q, α̂), besides the generated M(q, α) the controller uses.
    """
    q1, q2 = float(q[0]), float(q[1])
    al = np.asarray(alpha_hat, dtype=float)
    reg = model.regressor_scalar
    y0 = np.array(reg(q1, q2, 0.0, 0.0, 0.0, 0.0)).reshape(2, 5)
    cols = [(np.array(reg(q1, q2, 0.0, 0.0, *e)).reshape(2, 5) - y0) @ al
            for e in ((1.0, 0.0), (0.0, 1.0))]
    return np.column_stack(cols)


def _mass_hat(reg, q1: float, q2: float, dq1: float, dq2: float,
              al: tuple[float, ...]) -> tuple[float, float, float, tuple[float, ...]]:
    """(M̂11, M̂12, M̂22, Y(q, q̇, 0)) from scalars: M̂ = M(q, α̂) generated, Y row-major 2×5."""
    m11, m12, m22 = generated().mass_alpha(q1, q2, al)
    return m11, m12, m22, reg(q1, q2, dq1, dq2, 0.0, 0.0)


# ----- design -------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class AdaptiveDesign:
    """Adaptive inverse-dynamics design.

    Attributes
    ----------
    outer : OuterLoopDesign
        K, poles, A_cl.
    Q, P : ndarray, shape (4, 4)
        Lyapunov weight and solution of A_clᵀ P + P A_cl = −Q.
    BtP : ndarray, shape (2, 4)
        Bᵀ P.
    Gamma : ndarray, shape (5,)
        Diagonal of Γ > 0 (the law uses Γ⁻¹: larger Γ adapts more slowly).
    alpha0 : ndarray, shape (5,)
        α̂(0) (kg·m², kg·m², kg·m², kg·m, kg·m).
    delta : float
        Margin of the positive-definiteness set S, kg·m².
    """

    outer: OuterLoopDesign
    Q: np.ndarray
    P: np.ndarray
    BtP: np.ndarray
    Gamma: np.ndarray
    alpha0: np.ndarray
    delta: float

    def as_dict(self) -> dict:
        """JSON-ready design record."""
        return {**self.outer.as_dict(), "P": self.P.tolist(), "Q": self.Q.tolist(),
                "Gamma": self.Gamma.tolist(), "alpha0": self.alpha0.tolist(),
                "delta": self.delta}


def adaptive_design(*, alpha0, poles=DEFAULT_POLES, Q=DEFAULT_Q_ADAPTIVE,
                    Gamma=DEFAULT_GAMMA, delta: float = DEFAULT_DELTA) -> AdaptiveDesign:
    """Outer loop, P and adaptation gains (pure).

    Parameters
    ----------
    alpha0 : array_like, shape (5,)
        Initial estimate α̂(0); must lie in S (M̂ positive definite with margin δ).
    poles : array_like, shape (4,)
        Error-dynamics poles, 1/s.
    Q : array_like, shape (4,) or (4, 4)
        Lyapunov weight.
    Gamma : array_like, shape (5,)
        Diagonal of Γ, all > 0.
    delta : float
        Margin of S, kg·m², > 0.

    Raises
    ------
    TrackingDesignError
        Bad poles, Q, Γ, δ, or α̂(0) outside S.
    """
    G = np.asarray(Gamma, dtype=float).ravel()
    if G.size != 5 or not np.all(np.isfinite(G)) or np.any(G <= 0):
        raise TrackingDesignError(f"Gamma needs 5 finite values > 0 (its diagonal), got {Gamma!r}")
    if not (math.isfinite(delta) and delta > 0):
        raise TrackingDesignError(f"delta must be a finite number > 0, got {delta!r}")
    a0 = np.asarray(alpha0, dtype=float).ravel()
    if a0.size != 5 or not np.all(np.isfinite(a0)):
        raise TrackingDesignError(f"alpha0 needs 5 finite values, got {alpha0!r}")
    if pd_margin(a0, delta=delta) < 0:
        raise TrackingDesignError(f"alpha0 = {a0.tolist()} gives an inertia matrix that is not "
                                  f"positive definite with margin {delta} (need √(d(a−d)) − |b| "
                                  f"≥ δ)")
    outer = outer_loop(poles)
    Qm = np.asarray(Q, dtype=float)
    P = lyapunov_P(outer.A_cl, Qm)
    Qfull = np.diag(Qm) if Qm.ndim == 1 else Qm
    return AdaptiveDesign(outer=outer, Q=Qfull, P=P, BtP=P[2:, :].copy(), Gamma=G, alpha0=a0,
                          delta=float(delta))


# ----- runtime ------------------------------------------------------------------------------
class AdaptiveInverseDynamics(_Tracking):
    """u = Y(q, q̇, q̈_d − K ξ) α̂ [+ D q̇], α̂' = −Γ⁻¹ (M̂⁻¹ Y(q, q̇, q̈))ᵀ BᵀPξ.

    Parameters
    ----------
    params : RobotParams or str
        The design model: it fixes g inside Y and the known damping D (zero
        for ``course``); its α is *not* used (the estimate starts at
        ``design.alpha0``).
    trajectory : CubicTrajectory
        The reference.
    design : AdaptiveDesign
        From :func:`adaptive_design`.
    adapt : bool
        False freezes α̂ at α̂(0) (the a6-nominal experiment).
    compensate_damping : bool
        Add the design model's D q̇ (known, not adapted).
    accel_filter_tau : float
        Time constant (s) of the first-order low-pass on the velocity-difference
        acceleration estimate used on sampled backends; 0 = none (default:
        the physics robot's velocities are noise-free unless asked otherwise).

    Notes
    -----
    State z = α̂ (5,). ``needs_acceleration`` is True: the model backend passes
    the exact q̈ to :meth:`derivative`; :meth:`advance` (sampled backends)
    estimates it (module notes).
    """

    needs_acceleration = True

    def __init__(self, params: RobotParams | str, trajectory: CubicTrajectory, *,
                 design: AdaptiveDesign, adapt: bool = True, compensate_damping: bool = True,
                 accel_filter_tau: float = 0.0) -> None:
        p = get_params(params)
        self.params = p
        self.model = RobotModel(p)
        self.design = design
        self.adapt = bool(adapt)
        self._reg = self.model.regressor_scalar
        self._D = ((p.damping1, p.damping2) if compensate_damping else (0.0, 0.0))
        self._BtP = tuple(tuple(float(v) for v in row) for row in design.BtP)
        self._ginv = tuple(1.0 / float(g) for g in design.Gamma)
        self._alpha0 = np.array(design.alpha0, dtype=float)
        self._delta = design.delta
        if not (math.isfinite(accel_filter_tau) and accel_filter_tau >= 0):
            raise TrackingDesignError(f"accel_filter_tau must be >= 0 s, got {accel_filter_tau!r}")
        self.accel_filter_tau = float(accel_filter_tau)
        self._prev: tuple[float, np.ndarray] | None = None
        self._acc: np.ndarray | None = None
        super().__init__(trajectory, design.outer)

    # ----- Controller -----------------------------------------------------------------------
    def initial_state(self, y0) -> np.ndarray:
        """α̂(0), shape (5,) (the design's α0, whatever is measured first)."""
        return np.array(self.design.alpha0, dtype=float)

    def reset(self, y0=None) -> None:
        """α̂ back to α̂(0); the acceleration estimator forgets its past samples."""
        super().reset(y0)
        self._prev = None
        self._acc = None

    def output(self, t, y, z):
        """Torques u = Y(q, q̇, q̈_d − K ξ) z + D q̇ (2,) N·m with z = α̂. Pure."""
        _, _, _, _, a1, a2 = self._xi_a(t, y)
        q1, q2, dq1, dq2 = float(y[0]), float(y[1]), float(y[2]), float(y[3])
        Y = self._reg(q1, q2, dq1, dq2, a1, a2)
        z0, z1, z2, z3, z4 = float(z[0]), float(z[1]), float(z[2]), float(z[3]), float(z[4])
        u1 = Y[0] * z0 + Y[1] * z1 + Y[2] * z2 + Y[3] * z3 + Y[4] * z4 + self._D[0] * dq1
        u2 = Y[5] * z0 + Y[6] * z1 + Y[7] * z2 + Y[8] * z3 + Y[9] * z4 + self._D[1] * dq2
        return np.array([u1, u2])

    def derivative(self, t, y, z, u, ddq):
        """α̂' = −Γ⁻¹ Yᵀ(q, q̇, q̈) M̂⁻¹ BᵀPξ, projected on the boundary of S.

        ``ddq`` (2,) is q̈: exact from the model backend (continuous timing), the
        estimate of :meth:`advance` on sampled backends.
        """
        if not self.adapt:
            return np.zeros(5)
        e1, e2, de1, de2, _, _ = self._xi_a(t, y)
        (p00, p01, p02, p03), (p10, p11, p12, p13) = self._BtP
        w1 = p00 * e1 + p01 * e2 + p02 * de1 + p03 * de2
        w2 = p10 * e1 + p11 * e2 + p12 * de1 + p13 * de2
        q1, q2, dq1, dq2 = float(y[0]), float(y[1]), float(y[2]), float(y[3])
        al = (float(z[0]), float(z[1]), float(z[2]), float(z[3]), float(z[4]))
        m11, m12, m22, _ = _mass_hat(self._reg, q1, q2, dq1, dq2, al)
        det = m11 * m22 - m12 * m12
        s1 = (m22 * w1 - m12 * w2) / det  # s = M̂⁻¹ w
        s2 = (m11 * w2 - m12 * w1) / det
        Y = self._reg(q1, q2, dq1, dq2, float(ddq[0]), float(ddq[1]))
        gi = self._ginv
        rate = [-gi[i] * (Y[i] * s1 + Y[5 + i] * s2) for i in range(5)]
        # gradient projection on the boundary of S (Γ metric): remove the outward part
        if pd_margin(al, delta=self._delta) <= 0.0:
            ga, gb, gd = _grad_f(al[0], al[1], al[2])
            out = ga * rate[0] + gb * rate[1] + gd * rate[2]
            if out > 0.0:
                norm = ga * ga * gi[0] + gb * gb * gi[1] + gd * gd * gi[2]
                k = out / norm
                rate[0] -= k * gi[0] * ga
                rate[1] -= k * gi[1] * gb
                rate[2] -= k * gi[2] * gd
        return np.array(rate)

    def advance(self, t, y, u, dt) -> None:
        """Move α̂ on a sampled backend (see the module notes for the q̈ estimate)."""
        if not self.adapt:
            return
        y = np.asarray(y, dtype=float)
        u = np.asarray(u, dtype=float)
        prev, self._prev = self._prev, (float(t), y.copy())
        if prev is None:
            return  # no velocity difference yet: α̂ held over the first interval
        t_prev, y_prev = prev
        h = float(t) - t_prev
        if not h > 0.0:
            return
        raw = (y[2:] - y_prev[2:]) / h  # rad/s²: mean q̈ over [t_prev, t]
        if self.accel_filter_tau > 0.0 and self._acc is not None:
            beta = 1.0 - math.exp(-h / self.accel_filter_tau)
            self._acc = self._acc + beta * (raw - self._acc)
        else:
            self._acc = raw
        ym = 0.5 * (y + y_prev)  # the interval's midpoint state
        tm = t_prev + 0.5 * h
        acc = self._acc
        z = rk4_advance(lambda tt, zz: self.derivative(tm, ym, zz, u, acc), t_prev,
                        np.asarray(self.state, dtype=float), h, substeps=1)
        self.state = project_alpha(z, self._alpha0, delta=self._delta)

    def signals(self, t, y, z):
        """Logged per sample: ``alpha_hat`` (5,) and ``pd_margin`` (≥ 0 inside S, kg·m²)."""
        return {"alpha_hat": np.array(z, dtype=float),
                "pd_margin": pd_margin(z, delta=self._delta)}

    @classmethod
    def batch(cls, controllers: list[AdaptiveInverseDynamics]) -> ControllerBatch | None:
        """N adaptive laws as one :class:`~rrbot_lab.control.batched.ControllerBatch`
        (None when they differ in ``adapt`` or the acceleration filter)."""
        first = controllers[0]
        if any(c.adapt != first.adapt or c.accel_filter_tau != first.accel_filter_tau
               for c in controllers):
            return None
        return _AdaptiveBatch(controllers)


def _margins(Z: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """:func:`pd_margin` of N estimates (N, 5) → (N,), the generated pd_terms elementwise."""
    m22, det0, det2 = vectorized_model().pd_terms(tuple(Z[:, j] for j in range(5)))
    ok = (np.asarray(m22) > 0.0) & (np.asarray(det0) > 0.0)
    root0 = np.where(ok, np.sqrt(np.where(ok, det0, 0.0)), 0.0)
    return root0 - np.sqrt(det2) - delta


class _AdaptiveBatch(TrackingBatch):
    """Adaptive inverse dynamics for N robots, each with its own α̂ (the expressions of
    AdaptiveInverseDynamics; a robot on the boundary of S takes the scalar projection)."""

    def __init__(self, controllers) -> None:
        super().__init__(controllers)
        first = controllers[0]
        self.adapt = first.adapt
        self.tau = first.accel_filter_tau
        self._preg = stack_params([c.model._p for c in controllers])
        self._D = np.array([c._D for c in controllers], dtype=float)  # (N, 2)
        self._BtP = np.array([c._BtP for c in controllers], dtype=float)  # (N, 2, 4)
        self._ginv = np.array([c._ginv for c in controllers], dtype=float)  # (N, 5)
        self._alpha0 = np.array([c._alpha0 for c in controllers], dtype=float)  # (N, 5)
        self._delta = np.array([c._delta for c in controllers], dtype=float)
        self._prev: tuple[float, np.ndarray] | None = None
        self._acc: np.ndarray | None = None

    def initial_state(self, Y0):
        """α̂(0) of every robot, (N, 5)."""
        return self._alpha0.copy()

    def reset(self, Y0) -> None:
        """α̂ back to α̂(0); the acceleration estimates forget their past."""
        super().reset(Y0)
        self._prev = None
        self._acc = None

    def _reg(self, q1, q2, dq1, dq2, a1, a2):
        return self._gen.regressor(q1, q2, dq1, dq2, a1, a2, self._preg)

    def output(self, t, Y, Z):
        """U = Y(q, q̇, a) α̂ + D q̇, (N, 2)."""
        _, _, _, _, a1, a2 = self.xi_a(t, Y)
        dq1, dq2 = Y[:, 2], Y[:, 3]
        R = self._reg(Y[:, 0], Y[:, 1], dq1, dq2, a1, a2)
        z0, z1, z2, z3, z4 = (Z[:, j] for j in range(5))
        u1 = R[0] * z0 + R[1] * z1 + R[2] * z2 + R[3] * z3 + R[4] * z4 + self._D[:, 0] * dq1
        u2 = R[5] * z0 + R[6] * z1 + R[7] * z2 + R[8] * z3 + R[9] * z4 + self._D[:, 1] * dq2
        return np.stack(np.broadcast_arrays(u1, u2), axis=1)

    def derivative(self, t, Y, Z, U, DDQ=None):
        """α̂' (N, 5); robots on the boundary of S projected by their own object."""
        if not self.adapt:
            return np.zeros_like(Z)
        e1, e2, de1, de2, _, _ = self.xi_a(t, Y)
        p = self._BtP
        w1 = p[:, 0, 0] * e1 + p[:, 0, 1] * e2 + p[:, 0, 2] * de1 + p[:, 0, 3] * de2
        w2 = p[:, 1, 0] * e1 + p[:, 1, 1] * e2 + p[:, 1, 2] * de1 + p[:, 1, 3] * de2
        q1, q2, dq1, dq2 = Y[:, 0], Y[:, 1], Y[:, 2], Y[:, 3]
        al = tuple(Z[:, j] for j in range(5))
        m11, m12, m22 = self._gen.mass_alpha(q1, q2, al)
        det = m11 * m22 - m12 * m12
        s1 = (m22 * w1 - m12 * w2) / det
        s2 = (m11 * w2 - m12 * w1) / det
        R = self._reg(q1, q2, dq1, dq2, DDQ[:, 0], DDQ[:, 1])
        gi = self._ginv
        rate = np.stack([-gi[:, i] * (R[i] * s1 + R[5 + i] * s2) for i in range(5)], axis=1)
        edge = np.flatnonzero(_margins(Z, self._delta) <= 0.0)
        tt = np.broadcast_to(np.asarray(t, dtype=float), (self.n,))
        for i in edge.tolist():  # rare: the scalar law's projection for this robot
            rate[i] = self.controllers[i].derivative(float(tt[i]), Y[i], Z[i], U[i], DDQ[i])
        return rate

    def advance(self, t, Y, U, dt) -> None:
        """α̂ over the last interval with the velocity-difference q̈ (as the scalar advance)."""
        if not self.adapt:
            return
        Y = np.array(Y, dtype=float)
        prev, self._prev = self._prev, (float(t), Y.copy())
        if prev is None:
            return
        t_prev, Y_prev = prev
        h = float(t) - t_prev
        if not h > 0.0:
            return
        raw = (Y[:, 2:] - Y_prev[:, 2:]) / h
        if self.tau > 0.0 and self._acc is not None:
            beta = 1.0 - math.exp(-h / self.tau)
            self._acc = self._acc + beta * (raw - self._acc)
        else:
            self._acc = raw
        ym = 0.5 * (Y + Y_prev)
        tm = t_prev + 0.5 * h
        acc = self._acc
        z = np.asarray(self.state, dtype=float)
        k1 = self.derivative(tm, ym, z, U, acc)  # control.base.rk4_advance, one substep
        k2 = self.derivative(tm, ym, z + h / 2 * k1, U, acc)
        k3 = self.derivative(tm, ym, z + h / 2 * k2, U, acc)
        k4 = self.derivative(tm, ym, z + h * k3, U, acc)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        for i in np.flatnonzero(_margins(z, self._delta) < 0.0).tolist():
            z[i] = project_alpha(z[i], self._alpha0[i], delta=float(self._delta[i]))
        self.state = z

    def signals(self, t, Y, Z):
        """``alpha_hat`` (N, 5) and ``pd_margin`` (N,)."""
        return {"alpha_hat": np.array(Z, dtype=float), "pd_margin": _margins(Z, self._delta)}
