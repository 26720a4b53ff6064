"""Why the course model and the physics robot part: the a1 comparison, cause by cause.

From (30°, 45°, 0, 0) with u = 0 the ``course`` model (the handouts: l1 = 1 m,
no damping) and the physics robot (MuJoCo, the URDF: l1 = 0.9 m, damping
0.7 N·m·s/rad) look nothing alike after a fraction of a second. Changing the
model one URDF fact at a time shows where the gap comes from (measured with
:func:`passive_discrepancy`, 10 s, 1 kHz samples, wrapped joint-angle gap)::

    model                              RMS gap    max gap   gap > 1° from
    course                             86°        180°      0.13 s
    course + 0.9 m joint spacing       90°        180°      0.14 s
    course + damping 0.7               10.5°      22.4°     0.29 s
    course + spacing + damping         0.038°     0.164°    never
    gazebo (computed from the URDF)    0.039°     0.173°    never

Damping is the big one (without it the arm swings for ever, with it the arm
settles hanging down); the joint spacing matters only once damping is in (on
an undamped, chaotic arm any change parts the runs within a swing). What is
left between ``gazebo`` and the physics robot is the physics integrator, not
the model: MuJoCo's semi-implicit Euler at 1 ms (Gazebo's scheme, first
order) is within ~0.17° of the exact solution, and RK4 at the same step within
~0.004° (what remains is the 2e-5 kg camera and laser, see ``params.py``).

How long do model (gazebo) and physics agree, and must they part?
------------------------------------------------------------------
On the real, damped robot they agree to ~0.17° over the whole run and do not
part: after the first second the gap *shrinks*, because damping makes the
flow contracting and both runs converge to the same hanging equilibrium. A
perturbation of 1e-9 rad in θ1 stays ~1e-9 and then decays (fitted growth
rate λ ≈ −0.22 s⁻¹ over 10 s).

They *would* part on an undamped arm (the ``course`` model's world): the
passive double pendulum from (30°, 45°) is chaotic, a 1e-9 rad perturbation
grows like e^{λt} with λ ≈ 2.2 s⁻¹ (an e-fold every ~0.45 s, ×10 every ~1 s,
measured by :func:`growth_rate` on two RK4 runs). Euler's O(h) error of a few
1e-3 rad in the first swing is then amplified past 1° at 1.22 s (undamped
model vs undamped physics robot, ``passive_discrepancy()["undamped"]``) and
to O(1 rad) by ~3 s: no fixed-step simulator can follow such a trajectory for
long, which is why assignment 1 checks energy, not the trajectory, on the
undamped model. (Sources: Shinbrot et al., "Chaos in a double pendulum",
Am. J. Phys. 60, 491 (1992); the growth rates here are measured, not quoted.)
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..control.base import ZeroController
from ..model.numeric import wrap
from ..params import RobotParams, course, gazebo
from .model_backend import simulate_model
from .physics import load_mujoco_model, simulate_physics
from .result import SimResult

__all__ = ["X0", "gap_stats", "growth_rate", "model_variants", "passive_discrepancy"]

X0 = tuple(np.radians([30.0, 45.0, 0.0, 0.0]).tolist())  # assignment 1's start (DESIGN.md)
RATE_HZ = 1000.0  # Hz: the physics robot sampled at every 1 ms step
GAP_THRESHOLD_DEG = 1.0  # deg, "the runs have parted"
_MODEL_TOL = {"rtol": 1e-10, "atol": 1e-12}  # the model runs are the exact reference


def model_variants() -> dict[str, RobotParams]:
    """The course model with the URDF's facts added one at a time, then the gazebo set."""
    c, g = course(), gazebo()
    damp = {"damping1": g.damping1, "damping2": g.damping2}
    return {
        "course": c,
        "course + 0.9 m spacing": c.with_(name="course+spacing", l1=g.l1),
        "course + damping": c.with_(name="course+damping", **damp),
        "course + spacing + damping": c.with_(name="course+spacing+damping", l1=g.l1, **damp),
        "gazebo": g,
    }


def gap_stats(a: SimResult, b: SimResult) -> dict[str, float | None]:
    """Joint-angle gap between two runs on the same time grid.

    Returns ``rms_deg`` (over samples and both joints), ``max_deg`` and
    ``t_exceeds_1deg_s`` (first sample where either joint is more than 1° off;
    None if never). Angles are compared wrapped to (−180°, 180°] (the
    configuration difference; a full extra turn is no gap).
    """
    n = min(len(a.t), len(b.t))
    if n == 0:
        raise ValueError("gap_stats needs two runs with at least one sample each")
    if not np.allclose(a.t[:n], b.t[:n], atol=1e-9):
        raise ValueError("gap_stats needs two runs sampled at the same times")
    e = np.degrees(np.abs(wrap(a.q[:n] - b.q[:n])))
    worst = e.max(axis=1)
    over = np.nonzero(worst > GAP_THRESHOLD_DEG)[0]
    return {"rms_deg": float(np.sqrt(np.mean(e**2))), "max_deg": float(worst.max()),
            "t_exceeds_1deg_s": float(a.t[over[0]]) if over.size else None}


def growth_rate(*, damped: bool = True, duration: float = 10.0, delta: float = 1e-9,
                x0=X0) -> dict[str, float]:
    """Finite-time growth rate λ (1/s) of a tiny perturbation on the physics robot.

    Two MuJoCo RK4 runs at 1 ms (fixed step, so both see the same truncation
    pattern and their difference is the dynamics') from ``x0`` and ``x0`` with
    θ1 + ``delta``; λ is the least-squares slope of ln|Δq| while the gap is
    between 10·delta and 1e-2 rad (before it saturates), or over the whole run
    if it never grows that far. ``damped=False`` zeroes the joint damping.

    Returns
    -------
    dict
        ``lambda_per_s``, ``efold_s`` (1/λ, inf if λ ≤ 0), ``gap_end_rad``.
    """
    m = load_mujoco_model(integrator="rk4", without_sensor_links=True)
    if not damped:
        m.dof_damping[:] = 0.0
    steps = int(round(duration / m.opt.timestep))
    every = 10  # sample each 10 ms
    runs = []
    for d0 in (0.0, delta):
        d = mujoco.MjData(m)
        d.qpos[:] = [x0[0] + d0, x0[1]]
        d.qvel[:] = x0[2:]
        out = [d.qpos.copy()]
        for _ in range(steps // every):
            mujoco.mj_step(m, d, nstep=every)
            out.append(d.qpos.copy())
        runs.append(np.array(out))
    t = np.arange(len(runs[0])) * every * m.opt.timestep
    gap = np.abs(runs[1] - runs[0]).max(axis=1)
    gap[0] = delta
    use = (gap > 10 * delta) & (gap < 1e-2)
    if use.sum() < 5:
        use = gap > 0
    lam = float(np.polyfit(t[use], np.log(gap[use]), 1)[0])
    return {"lambda_per_s": lam, "efold_s": 1 / lam if lam > 0 else math.inf,
            "gap_end_rad": float(gap[-1])}


def passive_discrepancy(*, duration: float = 10.0) -> dict:
    """Quantify, cause by cause, why the course model and the physics robot differ (u = 0).

    Runs from (30°, 45°, 0, 0): the model (rtol 1e-10) with each of
    :func:`model_variants`, and the physics robot at 1 kHz (Euler, the
    default, and RK4 to separate integrator from model).

    Parameters
    ----------
    duration : float
        Simulated time, s.

    Returns
    -------
    dict
        ``causes``: {name: {``rms_deg``, ``max_deg``, ``t_exceeds_1deg_s``,
        ``params`` (dict)}} in the order course → gazebo, each the gap to the
        physics robot; ``integrator``: the same numbers for model (gazebo) vs the
        physics robot with RK4 (what is left is the sensors' 2e-5 kg);
        ``undamped``: model (gazebo without damping) vs an undamped physics
        robot (Euler), showing the chaotic parting; ``growth``: {``damped``,
        ``undamped``} from :func:`growth_rate`; ``agreement_s``: how long model
        (gazebo) and physics stay within 1° (``duration`` if throughout);
        ``results``: {name: SimResult} for plotting (``physics``,
        ``physics_rk4``, each model variant, ``undamped_model``,
        ``undamped_physics``); ``x0``, ``duration``.
    """
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration={duration!r} must be a finite number of seconds > 0")
    zero = ZeroController()
    dt = 1.0 / RATE_HZ
    physics = simulate_physics(zero, x0=X0, duration=duration, rate_hz=RATE_HZ)
    physics_rk4 = simulate_physics(zero, x0=X0, duration=duration, rate_hz=RATE_HZ,
                                   integrator="rk4")
    results: dict[str, SimResult] = {"physics": physics, "physics_rk4": physics_rk4}
    causes: dict[str, dict] = {}
    for name, params in model_variants().items():
        r = simulate_model(zero, params=params, x0=X0, duration=duration, sample_dt=dt,
                           **_MODEL_TOL)
        results[name] = r
        causes[name] = {**gap_stats(r, physics), "params": params.as_dict()}
    integrator = gap_stats(results["gazebo"], physics_rk4)

    # the same comparison without damping: the chaotic double pendulum
    undamped = gazebo().with_(name="gazebo-undamped", damping1=0.0, damping2=0.0)
    und_model = simulate_model(zero, params=undamped, x0=X0, duration=duration, sample_dt=dt,
                               **_MODEL_TOL)
    und_phys = _undamped_physics(duration)
    results["undamped_model"], results["undamped_physics"] = und_model, und_phys
    t_part = causes["gazebo"]["t_exceeds_1deg_s"]
    return {
        "x0": X0, "duration": float(duration), "causes": causes, "integrator": integrator,
        "undamped": gap_stats(und_model, und_phys),
        "growth": {"damped": growth_rate(damped=True, duration=duration),
                   "undamped": growth_rate(damped=False, duration=duration)},
        "agreement_s": float(duration) if t_part is None else t_part,
        "results": results,
    }


def _undamped_physics(duration: float) -> SimResult:
    """The physics robot with its joint damping zeroed (Euler, 1 ms), sampled at 1 kHz."""
    m = load_mujoco_model()
    m.dof_damping[:] = 0.0
    d = mujoco.MjData(m)
    d.qpos[:] = X0[:2]
    n = int(round(duration * RATE_HZ))
    X = np.empty((n + 1, 4))
    X[0] = [*d.qpos, *d.qvel]
    for i in range(n):
        mujoco.mj_step(m, d)
        X[i + 1, :2], X[i + 1, 2:] = d.qpos, d.qvel
    return SimResult(t=np.arange(n + 1) / RATE_HZ, x=X, u=np.zeros((n + 1, 2)),
                     backend="physics", plant="urdf-undamped",
                     meta={"timestep": m.opt.timestep, "integrator": "euler"})
