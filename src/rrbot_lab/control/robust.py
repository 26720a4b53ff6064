"""Robust inverse dynamics with nominal parameters, and its boundary-layer variant (assignment 5).

With the nominal model (m̂ = 0.75 kg, Î = 0.063 kg·m²; DESIGN.md) the inner
loop u = M̂(q) v + Ĉ q̇ + ĝ no longer linearizes exactly: the error obeys

    ξ' = A_cl ξ + B (v_r + η),   η = (M⁻¹M̂ − I) v + M⁻¹ (ĥ − h),

and the robust term v_r, designed from a bound ‖η‖ ≤ ρ, is the unit-vector
control (Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*,
ch. "Nonlinear and multivariable control", robust inverse dynamics)::

    v = q̈_d − K ξ + v_r,   w = BᵀPξ,
    v_r = −ρ w / ‖w‖                (‖w‖ > 0; 0 at w = 0),

with P = Pᵀ > 0 from A_clᵀ P + P A_cl = −Q. Then V = ξᵀPξ has
V' = −ξᵀQξ + 2 wᵀ(v_r + η) ≤ −ξᵀQξ. The switching on ‖w‖ = 0 chatters;
the *boundary layer* (Slotine & Li, *Applied Nonlinear Control*, 1991,
§7.2) replaces it inside ‖w‖ ≤ φ by the linear ramp

    v_r = −ρ w / φ                  (‖w‖ ≤ φ),

continuous in w, bounded by ρ, at the price of a residual error: ξ is only
ultimately bounded (‖w‖ of order φ) instead of converging.

Defaults (chosen to meet DESIGN.md's tracking spec with |τ1| ≤ 20, |τ2| ≤ 10
N·m on both the course model and the physics robot; the reasons are in
:mod:`rrbot_lab.experiments.tracking`): ``DEFAULT_RHO`` = 3.4 rad/s²,
``DEFAULT_PHI`` = 0.3, ``DEFAULT_Q`` = diag(100, 1000, 1, 10).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import RobotParams
from .batched import ControllerBatch, scalar_hypot
from .computed_torque import (
    DEFAULT_POLES,
    ComputedTorque,
    OuterLoopDesign,
    TrackingBatch,
    TrackingDesignError,
    double_integrator,
    lyapunov_P,
    outer_loop,
)
from .trajectory import CubicTrajectory

__all__ = [
    "DEFAULT_PHI",
    "DEFAULT_Q",
    "DEFAULT_RHO",
    "RobustDesign",
    "RobustInverseDynamics",
    "robust_design",
    "robust_term",
]

#: robust gain ρ, rad/s²: the bound on ‖η‖ assumed (experiments/tracking.py explains 3.4)
DEFAULT_RHO = 3.4
#: boundary-layer width φ on ‖w‖, w = BᵀPξ (per joint w_j = p12_j e_j + p22_j ė_j; with the
#: default Q, p22 = 0.667 s (joint 1) and 6.67 s (joint 2) times rad/s)
DEFAULT_PHI = 0.3
#: diagonal of the Lyapunov weight Q (A_clᵀP + PA_cl = −Q) on ξ = [e1, e2, ė1, ė2]
DEFAULT_Q = (100.0, 1000.0, 1.0, 10.0)


def robust_term_scalar(w1: float, w2: float, rho: float, phi: float) -> tuple[float, float]:
    """v_r from w = BᵀPξ as floats: −ρ w/‖w‖, or −ρ w/φ inside ‖w‖ ≤ φ (φ > 0)."""
    n = math.hypot(w1, w2)
    if phi > 0.0 and n <= phi:
        s = rho / phi
    elif n == 0.0:
        return 0.0, 0.0
    else:
        s = rho / n
    return -s * w1, -s * w2


def robust_term(w, *, rho: float, phi: float = 0.0) -> np.ndarray:
    """The robust term v_r (2,) in rad/s² for w = BᵀPξ (2,).

    ``phi = 0`` is the pure unit-vector control (v_r = 0 at w = 0); ``phi > 0``
    the boundary layer. Always ‖v_r‖ ≤ ρ; with φ > 0 it is continuous in w.
    """
    w = np.asarray(w, dtype=float)
    return np.array(robust_term_scalar(float(w[0]), float(w[1]), float(rho), float(phi)))


@dataclass(frozen=True, eq=False)
class RobustDesign:
    """Robust inverse-dynamics design.

    Attributes
    ----------
    outer : OuterLoopDesign
        K, poles, A_cl of the outer loop.
    Q, P : ndarray, shape (4, 4)
        Lyapunov weight and solution of A_clᵀ P + P A_cl = −Q.
    BtP : ndarray, shape (2, 4)
        Bᵀ P: w = BᵀPξ is the switching variable.
    rho : float
        Robust gain ρ (rad/s²), the assumed bound on the uncertainty ‖η‖.
    phi : float
        Boundary-layer width φ (units of w); 0 for the pure unit-vector law.
    """

    outer: OuterLoopDesign
    Q: np.ndarray
    P: np.ndarray
    BtP: np.ndarray
    rho: float
    phi: float

    def as_dict(self) -> dict:
        """JSON-ready design record (``K``, ``poles``, ``P``, ``Q``, ``rho``, ``phi``)."""
        return {**self.outer.as_dict(), "P": self.P.tolist(), "Q": self.Q.tolist(),
                "rho": self.rho, "phi": self.phi}


def robust_design(*, poles=DEFAULT_POLES, Q=DEFAULT_Q, rho: float = DEFAULT_RHO,
                  phi: float = 0.0) -> RobustDesign:
    """Outer loop, Lyapunov P and robust-term settings (pure).

    Parameters
    ----------
    poles : array_like, shape (4,)
        Error-dynamics poles (1/s).
    Q : array_like, shape (4,) or (4, 4)
        Lyapunov weight (diagonal or full), symmetric positive definite.
    rho : float
        Robust gain ρ ≥ 0, rad/s².
    phi : float
        Boundary-layer width φ ≥ 0 (0: no boundary layer).

    Raises
    ------
    TrackingDesignError
        Bad poles, Q, ρ or φ.
    """
    if not (math.isfinite(rho) and rho >= 0):
        raise TrackingDesignError(f"rho must be a finite number >= 0 (rad/s²), got {rho!r}")
    if not (math.isfinite(phi) and phi >= 0):
        raise TrackingDesignError(f"phi must be a finite number >= 0, got {phi!r}")
    outer = outer_loop(poles)
    Qm = np.asarray(Q, dtype=float)
    P = lyapunov_P(outer.A_cl, Qm)
    _, B = double_integrator()
    Qfull = np.diag(Qm) if Qm.ndim == 1 else Qm
    return RobustDesign(outer=outer, Q=Qfull, P=P, BtP=B.T @ P, rho=float(rho), phi=float(phi))


class RobustInverseDynamics(ComputedTorque):
    """u = M̂(q) (q̈_d − K ξ + v_r) + Ĉ q̇ + ĝ [+ D̂ q̇] with the robust term v_r.

    Parameters
    ----------
    params : RobotParams or str
        The controller's (nominal) model, e.g. :func:`rrbot_lab.params.nominal`.
    trajectory : CubicTrajectory
        The reference.
    design : RobustDesign
        From :func:`robust_design`.
    compensate_damping : bool
        Cancel the nominal model's D q̇ (zero for the course-based nominal set).
    """

    def __init__(self, params: RobotParams | str, trajectory: CubicTrajectory, *,
                 design: RobustDesign, compensate_damping: bool = True) -> None:
        self.design = design
        self._BtP = tuple(tuple(float(v) for v in row) for row in design.BtP)
        self._rho = design.rho
        self._phi = design.phi
        super().__init__(params, trajectory, outer=design.outer,
                         compensate_damping=compensate_damping)

    def _w(self, e1: float, e2: float, de1: float, de2: float) -> tuple[float, float]:
        (p00, p01, p02, p03), (p10, p11, p12, p13) = self._BtP
        return (p00 * e1 + p01 * e2 + p02 * de1 + p03 * de2,
                p10 * e1 + p11 * e2 + p12 * de1 + p13 * de2)

    def _v(self, e1, e2, de1, de2, a1, a2):
        w1, w2 = self._w(e1, e2, de1, de2)
        r1, r2 = robust_term_scalar(w1, w2, self._rho, self._phi)
        return a1 + r1, a2 + r2

    def signals(self, t, y, z):
        """Logged per sample: ``v_r`` (2,) rad/s² and ``w_norm`` = ‖BᵀPξ‖."""
        e1, e2, de1, de2, _, _ = self._xi_a(t, y)
        w1, w2 = self._w(e1, e2, de1, de2)
        return {"v_r": np.array(robust_term_scalar(w1, w2, self._rho, self._phi)),
                "w_norm": math.hypot(w1, w2)}

    @classmethod
    def batch(cls, controllers: list[RobustInverseDynamics]) -> ControllerBatch:
        """N robust laws as one :class:`~rrbot_lab.control.batched.ControllerBatch`."""
        return _RobustBatch(controllers)


class _RobustBatch(TrackingBatch):
    """Robust inverse dynamics for N robots (the expressions of RobustInverseDynamics)."""

    def __init__(self, controllers) -> None:
        super().__init__(controllers)
        self._BtP = np.array([c._BtP for c in controllers], dtype=float)  # (N, 2, 4)
        self._rho = np.array([c._rho for c in controllers], dtype=float)
        self._phi = np.array([c._phi for c in controllers], dtype=float)

    def _w(self, e1, e2, de1, de2):
        p = self._BtP
        return (p[:, 0, 0] * e1 + p[:, 0, 1] * e2 + p[:, 0, 2] * de1 + p[:, 0, 3] * de2,
                p[:, 1, 0] * e1 + p[:, 1, 1] * e2 + p[:, 1, 2] * de1 + p[:, 1, 3] * de2)

    def _term(self, w1, w2):
        """v_r (robust_term_scalar, elementwise)."""
        n = scalar_hypot(w1, w2)
        rho, phi = self._rho, self._phi
        inside = (phi > 0.0) & (n <= phi)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(inside, rho / np.where(phi > 0.0, phi, 1.0),
                         np.where(n == 0.0, 0.0, rho / np.where(n == 0.0, 1.0, n)))
        return -s * w1, -s * w2, n

    def v(self, e1, e2, de1, de2, a1, a2):
        """v = a + v_r."""
        r1, r2, _ = self._term(*self._w(e1, e2, de1, de2))
        return a1 + r1, a2 + r2

    def signals(self, t, Y, Z):
        """``v_r`` (N, 2) and ``w_norm`` (N,)."""
        e1, e2, de1, de2, _, _ = self.xi_a(t, Y)
        r1, r2, n = self._term(*self._w(e1, e2, de1, de2))
        return {"v_r": np.stack([r1, r2], axis=1), "w_norm": n}
