"""a2-lqr as a student writes it with python-control and SciPy: the peer of ``rrbot run a2-lqr``.

Closed-form course-set model (DESIGN.md reference values), ``control.lqr`` with a2-lqr's
Q and R, ``solve_ivp`` for 15 s at the model backend's tolerances, three PNG figures.
Usage: ``python benchmarks/peer_a2_lqr.py [OUT_DIR]`` (benchmarks/bench_cli.py times it).
"""
import sys
from pathlib import Path

import control
import matplotlib
import numpy as np
from scipy.integrate import solve_ivp

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

a, b, d = 1.573, 0.45, 0.2865  # M(q) = [[a + 2b cos θ2, d + b cos θ2], [d + b cos θ2, d]]
g1, g2 = 14.2245, 4.4145  # (m1 r1 + m2 l1) g, m2 r2 g; θ from upright: V = g1 cos θ1 + g2 cos θ12
M0 = np.array([[a + 2 * b, d + b], [d + b, d]])
A = np.block([[np.zeros((2, 2)), np.eye(2)],
              [np.linalg.solve(M0, [[g1 + g2, g2], [g2, g2]]), np.zeros((2, 2))]])
B = np.vstack([np.zeros((2, 2)), np.linalg.inv(M0)])
K, _, E = control.lqr(A, B, np.eye(4), np.array([[1.0, -2.0], [-2.0, 4.1]]))


def f(t, x):
    q1, q2, dq1, dq2 = x
    e = np.array([(q1 + np.pi) % (2 * np.pi) - np.pi, (q2 + np.pi) % (2 * np.pi) - np.pi])
    u = -K @ np.r_[e, dq1, dq2]
    c, s = np.cos(q2), np.sin(q2)
    M = np.array([[a + 2 * b * c, d + b * c], [d + b * c, d]])
    h = np.array([-b * s * (2 * dq1 * dq2 + dq2**2) - g1 * np.sin(q1) - g2 * np.sin(q1 + q2),
                  b * s * dq1**2 - g2 * np.sin(q1 + q2)])
    return np.r_[dq1, dq2, np.linalg.solve(M, u - h)]


t = np.linspace(0, 15, 1501)
sol = solve_ivp(f, (0, 15), np.radians([30, 45, 0, 0]), t_eval=t, rtol=1e-8, atol=1e-10,
                max_step=0.01)
U = np.array([-K @ x for x in sol.y.T])
out = Path(sys.argv[1] if len(sys.argv) > 1 else "peer-out")
out.mkdir(parents=True, exist_ok=True)
fig, ax = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
for i, (name, unit) in enumerate([("θ1", "deg"), ("θ2", "deg"), ("θ̇1", "deg/s"), ("θ̇2", "deg/s")]):
    ax.flat[i].plot(t, np.degrees(sol.y[i]))
    ax.flat[i].set(ylabel=f"{name} ({unit})", xlabel="t (s)")
fig.savefig(out / "states.png", dpi=100)
fig, ax = plt.subplots(1, 2, figsize=(10, 3.4), sharex=True)
for i, lim in enumerate((20, 10)):
    ax[i].plot(t, U[:, i])
    ax[i].axhline(lim, ls="--", c="r")
    ax[i].axhline(-lim, ls="--", c="r")
    ax[i].set(ylabel=f"τ{i + 1} (N·m)", xlabel="t (s)")
fig.savefig(out / "inputs.png", dpi=100)
fig, ax = plt.subplots(figsize=(11, 5))
ax.plot(np.linalg.eigvals(A).real, np.linalg.eigvals(A).imag, "kx", label="open loop")
ax.plot(E.real, E.imag, "bo", label="A − BK")
ax.axvline(0, c="gray")
ax.legend()
fig.savefig(out / "eigenvalues.png", dpi=100)
print(f"K = {K.round(3).tolist()}, max|tau| = {np.abs(U).max(axis=0).round(2).tolist()}")
