"""Cubic polynomial joint trajectories (assignment 4's reference).

For each joint, the cubic ``q(t) = c0 + c1 s + c2 s² + c3 s³`` with
``s = t − t0`` meets four boundary conditions, position and velocity at ``t0``
and at ``tf`` (Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*,
ch. "Path and trajectory planning", cubic polynomial trajectories)::

    c0 = q0,   c1 = v0,
    c2 = (3 (qf − q0) − (2 v0 + vf) T) / T²,
    c3 = (2 (q0 − qf) + (v0 + vf) T) / T³,     T = tf − t0.

Outside ``[t0, tf]`` the reference is *held*: ``(q0, 0, 0)`` before ``t0`` and
``(qf, 0, 0)`` after ``tf``; at ``t0`` and ``tf`` themselves the polynomial
applies, so the boundary velocities are met there. (The tracking experiments
run 2 s past ``tf`` with the reference at rest; with nonzero ``vf`` the held
reference's velocity steps to zero just after ``tf``.)

DESIGN.md's reference, (180°, 90°) → (0, 0) in 10 s from rest to rest, is
:func:`course_reference`::

    θ1d(t) = π − 3πt²/100 + πt³/500,   θ2d(t) = π/2 − 3πt²/200 + πt³/1000.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CubicTrajectory", "TrajectoryError", "course_reference", "cubic_trajectory"]


class TrajectoryError(ValueError):
    """Boundary conditions a cubic cannot be built from (one line)."""


@dataclass(frozen=True, eq=False)
class CubicTrajectory:
    """Per-joint cubic polynomials on ``[t0, tf]``, held constant outside.

    Attributes
    ----------
    t0, tf : float
        Start and end time, s (``tf > t0``).
    coeffs : ndarray, shape (n, 4)
        Row j holds ``(c0, c1, c2, c3)`` of joint j in powers of ``s = t − t0``
        (rad, rad/s, rad/s², rad/s³).
    q0, qf : ndarray, shape (n,)
        Boundary positions, rad.
    v0, vf : ndarray, shape (n,)
        Boundary velocities, rad/s.
    """

    t0: float
    tf: float
    coeffs: np.ndarray
    q0: np.ndarray
    qf: np.ndarray
    v0: np.ndarray
    vf: np.ndarray

    def __post_init__(self) -> None:
        # plain-float copies for the hot path (controllers evaluate at every RK stage)
        object.__setattr__(self, "_c", tuple(tuple(float(v) for v in row) for row in self.coeffs))
        object.__setattr__(self, "_q0", tuple(float(v) for v in self.q0))
        object.__setattr__(self, "_qf", tuple(float(v) for v in self.qf))

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return len(self._c)

    def scalar(self, t: float) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
        """``(q_d, q̇_d, q̈_d)`` at time t as tuples of floats (rad, rad/s, rad/s²)."""
        if t < self.t0:
            z = (0.0,) * len(self._c)
            return self._q0, z, z
        if t > self.tf:
            z = (0.0,) * len(self._c)
            return self._qf, z, z
        s = t - self.t0
        q, dq, ddq = [], [], []
        for c0, c1, c2, c3 in self._c:
            q.append(c0 + s * (c1 + s * (c2 + s * c3)))
            dq.append(c1 + s * (2.0 * c2 + 3.0 * s * c3))
            ddq.append(2.0 * c2 + 6.0 * s * c3)
        return tuple(q), tuple(dq), tuple(ddq)

    def batch(self, t) -> tuple[tuple[np.ndarray, ...], ...]:
        """``(q_d, q̇_d, q̈_d)`` at times ``t`` (float or (N,)), each a tuple of n arrays.

        The expressions of :meth:`scalar`, elementwise (held outside ``[t0, tf]``).
        """
        t = np.asarray(t, dtype=float)
        lo, hi = (float(t), float(t)) if t.ndim == 0 else (float(t.min()), float(t.max()))
        if hi < self.t0 or lo > self.tf:  # every robot holds the same end
            held = self._q0 if hi < self.t0 else self._qf
            zero = np.zeros_like(t)
            return tuple(zero + v for v in held), (zero,) * len(held), (zero,) * len(held)
        inside = lo >= self.t0 and hi <= self.tf
        before, after = t < self.t0, t > self.tf
        s = t - self.t0
        q, dq, ddq = [], [], []
        for (c0, c1, c2, c3), a, b in zip(self._c, self._q0, self._qf, strict=True):
            qj = c0 + s * (c1 + s * (c2 + s * c3))
            dqj = c1 + s * (2.0 * c2 + 3.0 * s * c3)
            ddqj = 2.0 * c2 + 6.0 * s * c3
            if inside:
                q.append(qj)
                dq.append(dqj)
                ddq.append(ddqj)
                continue
            q.append(np.where(before, a, np.where(after, b, qj)))
            dq.append(np.where(before | after, 0.0, dqj))
            ddq.append(np.where(before | after, 0.0, ddqj))
        return tuple(q), tuple(dq), tuple(ddq)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_d, q̇_d, q̈_d)`` at time t, each shape (n,) (rad, rad/s, rad/s²)."""
        q, dq, ddq = self.scalar(float(t))
        return np.array(q), np.array(dq), np.array(ddq)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference at many times: three arrays of shape (len(t), n)."""
        rows = [self.scalar(float(ti)) for ti in np.asarray(t, dtype=float).ravel()]
        return tuple(np.array([r[k] for r in rows]) for k in range(3))  # type: ignore[return-value]

    def as_dict(self) -> dict:
        """JSON-ready description (times in s, angles in rad)."""
        return {"kind": "cubic", "t0": self.t0, "tf": self.tf, "q0": self.q0.tolist(),
                "qf": self.qf.tolist(), "v0": self.v0.tolist(), "vf": self.vf.tolist(),
                "coeffs": self.coeffs.tolist()}


def _vec(v, n: int | None, what: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
    if n is not None and arr.size == 1 and n > 1:
        arr = np.full(n, float(arr[0]))
    if n is not None and arr.size != n:
        raise TrajectoryError(f"{what} needs {n} values (one per joint), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise TrajectoryError(f"{what} must be finite, got {v!r}")
    return arr


def cubic_trajectory(*, t0: float = 0.0, tf: float, q0, qf, v0=0.0, vf=0.0) -> CubicTrajectory:
    """The per-joint cubic meeting ``q(t0) = q0, q̇(t0) = v0, q(tf) = qf, q̇(tf) = vf``.

    Parameters
    ----------
    t0, tf : float
        Start and end time, s; ``tf > t0``.
    q0, qf : array_like, shape (n,)
        Boundary positions, rad.
    v0, vf : array_like, shape (n,) or scalar
        Boundary velocities, rad/s (default 0: rest to rest).

    Returns
    -------
    CubicTrajectory

    Raises
    ------
    TrajectoryError
        If ``tf <= t0`` or the boundary values are not finite or mis-shaped.
    """
    t0, tf = float(t0), float(tf)
    if not (math.isfinite(t0) and math.isfinite(tf)) or tf <= t0:
        raise TrajectoryError(f"need finite t0 < tf, got t0={t0!r}, tf={tf!r}")
    q0a = _vec(q0, None, "q0")
    n = q0a.size
    qfa, v0a, vfa = _vec(qf, n, "qf"), _vec(v0, n, "v0"), _vec(vf, n, "vf")
    T = tf - t0
    c2 = (3.0 * (qfa - q0a) - (2.0 * v0a + vfa) * T) / T**2
    c3 = (2.0 * (q0a - qfa) + (v0a + vfa) * T) / T**3
    coeffs = np.column_stack([q0a, v0a, c2, c3])
    return CubicTrajectory(t0=t0, tf=tf, coeffs=coeffs, q0=q0a, qf=qfa, v0=v0a, vf=vfa)


def course_reference() -> CubicTrajectory:
    """DESIGN.md's reference: (180°, 90°) → (0°, 0°) in 10 s, rest to rest."""
    return cubic_trajectory(t0=0.0, tf=10.0, q0=[math.pi, math.pi / 2], qf=[0.0, 0.0])
