"""The physics robot: MuJoCo in Gazebo's place, loaded from the project's URDF.

Gazebo 11 + ``gazebo_ros_control`` gave the course an effort interface: a
torque command per joint, held until the next one and applied at every
physics step (1 ms, ODE), and ``/joint_states`` (unwrapped positions,
velocities, efforts, sim-time stamps) at 50 Hz. :class:`PhysicsRobot` is that
robot, with MuJoCo 4.0.1 loading ``assets/rrbot.urdf`` itself, so everything the
URDF says (0.9 m joint spacing, damping 0.7 N·m·s/rad, box inertias, the
1e-5 kg camera and laser) is really there. :func:`simulate_physics` runs any
:class:`~rrbot_lab.control.base.Controller` on it with the semantics and the
result type of :func:`~rrbot_lab.sim.model_backend.simulate_model`.

What MuJoCo makes of the URDF (measured, ``tests/test_physics.py``): the fixed
``link1`` (the 2 m pole) is fused into the world body, the camera and
``hokuyo`` links are fused into ``link3`` (mass 1.00002 kg, centre of mass
moved 5e-7 m sideways); ``joint1``/``joint2`` are hinges about +y whose qpos is
the unwrapped angle (continuous joints, as Gazebo reports them). MuJoCo
ignores ``<transmission>``; torques go in through ``qfrc_applied``.

Integrator
----------
The default is MuJoCo's ``Euler``: semi-implicit (symplectic) Euler,
``v⁺ = v + h·M⁻¹(τ − c)`` then ``q⁺ = q + h·v⁺``, with the joint damping
treated implicitly (``(M + h D) Δv``). That is the scheme of Gazebo's default
ODE "quick" world step at the same 1 ms (semi-implicit, first order), so the
physics robot carries the same O(h) integration error a student met in
Gazebo: from (30°, 45°) at rest the joint angles differ from an exact (rtol
1e-10) solution of the same equations by at most ~0.17° (at ~1 s), decaying
as damping settles the arm. ``integrator="rk4"`` brings that to ~1e-9 °
(fourth order) for reference runs. MuJoCo docs: "Numerical integration",
https://mujoco.readthedocs.io/en/stable/computation/index.html#numerical-integration;
Gazebo/ODE: Smith, *Open Dynamics Engine v0.5 User Guide*, §3.10 (the
first-order semi-implicit stepper).

Sensor noise
------------
``noise_std`` is either one number σ (rad): positions get N(0, σ²) and
velocities N(0, (10 s⁻¹ · σ)²), a convention that stands for a velocity obtained
from filtered position differences (noisier than the positions); or a pair
``(σ_q, σ_dq)`` in (rad, rad/s) to set both. Noise touches only what is
*measured* (:meth:`PhysicsRobot.joint_state`, the controller's ``y``), never
the true state. It comes from ``numpy.random.default_rng(seed)``, re-seeded on
:meth:`PhysicsRobot.reset`, so a seed reproduces a run exactly.
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ..control.base import Controller
from ..params import G, ParamsError, urdf_path
from .model_backend import DIVERGENCE_LIMIT
from .result import SimResult

__all__ = [
    "INTEGRATORS",
    "JOINT_NAMES",
    "SENSOR_LINKS",
    "VELOCITY_NOISE_SCALE",
    "PhysicsRobot",
    "compile_spec",
    "load_mujoco_model",
    "load_mujoco_spec",
    "simulate_physics",
]

#: the actuated joints, in the order of q, q̇ and u
JOINT_NAMES = ("joint1", "joint2")
#: fixed links MuJoCo fuses into link3 (camera + laser, 1e-5 kg each); children first
SENSOR_LINKS = ("camera_link_optical", "camera_link", "hokuyo_link")
#: velocity noise std per unit of position noise std, 1/s (see module docstring)
VELOCITY_NOISE_SCALE = 10.0
#: MuJoCo integrators by name (``mjtIntegrator``)
INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def _positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name}={value!r} must be a finite number > 0")
    return v


def load_mujoco_spec(
    urdf: str | Path | None = None,
    *,
    timestep: float = 0.001,
    without_sensor_links: bool = False,
    integrator: str = "euler",
) -> mujoco.MjSpec:
    """The URDF as an (uncompiled) ``mujoco.MjSpec`` with the physics robot's options.

    Same parameters and errors as :func:`load_mujoco_model`; for code that adds
    to the model before compiling (the video adds a floor, a light, colours).
    """
    path = Path(urdf) if urdf is not None else urdf_path()
    timestep = _positive("timestep", timestep)
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator={integrator!r} is unknown; valid: {', '.join(INTEGRATORS)}")
    if not path.is_file():
        raise ParamsError(f"URDF not found: {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        # MuJoCo's message spans lines ("XML parse error 6:\nError=..."): keep one line
        msg = " ".join(str(exc).split())
        raise ParamsError(f"URDF {path} could not be read by MuJoCo: {msg}") from None
    found = [j.name for j in spec.joints]
    for name in JOINT_NAMES:
        j = spec.joint(name)
        if j is None or j.type != mujoco.mjtJoint.mjJNT_HINGE:
            raise ParamsError(f"URDF {path}: needs continuous/revolute joints "
                              f"{', '.join(JOINT_NAMES)}; found {found or 'none'}")
    if without_sensor_links:
        for name in SENSOR_LINKS:
            body = spec.body(name)
            if body is not None:
                spec.delete(body)
    # belt and braces: nothing collides even if someone re-enables contacts; MuJoCo's
    # URDF default discardvisual would then drop these (now "visual") geoms, so keep them
    spec.compiler.discardvisual = False
    for geom in spec.geoms:
        geom.contype = 0
        geom.conaffinity = 0
    spec.option.timestep = timestep
    spec.option.integrator = INTEGRATORS[integrator]
    spec.option.gravity = [0.0, 0.0, -G]
    # no contacts; and no silent auto-reset on a non-finite acceleration: the NaN
    # stays in the state, so a diverging run is reported as diverged
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(
        mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    return spec


def compile_spec(spec: mujoco.MjSpec, path: str | Path | None = None) -> mujoco.MjModel:
    """Compile a spec from :func:`load_mujoco_spec`; errors as one-line ParamsError."""
    path = Path(path) if path is not None else urdf_path()
    try:
        model = spec.compile()
    except ValueError as exc:
        msg = " ".join(str(exc).split())
        raise ParamsError(f"URDF {path} does not compile in MuJoCo: {msg}") from None
    if model.nq != 2 or model.nv != 2:
        names = [model.joint(i).name for i in range(model.njnt)]
        raise ParamsError(f"URDF {path}: expected exactly 2 moving joints, MuJoCo found "
                          f"nq={model.nq} (joints: {names})")
    return model


def load_mujoco_model(
    urdf: str | Path | None = None,
    *,
    timestep: float = 0.001,
    without_sensor_links: bool = False,
    integrator: str = "euler",
) -> mujoco.MjModel:
    """Load the RRBot URDF into MuJoCo as the physics robot.

    Parameters
    ----------
    urdf : str or Path, optional
        The URDF file; default the project's ``assets/rrbot.urdf``.
    timestep : float
        Physics step, s (Gazebo's default 1 ms).
    without_sensor_links : bool
        Delete the camera and laser links (1e-5 kg each) before compiling, so
        that the model is exactly the two-body arm of the ``gazebo`` parameter
        set (used by the 1e-9 cross-validation).
    integrator : {"euler", "rk4", "implicit", "implicitfast"}
        MuJoCo integrator; ``euler`` (default) is closest to Gazebo/ODE (see
        the module docstring).

    Returns
    -------
    mujoco.MjModel
        Gravity −9.81 m/s² along z, contacts disabled (the links touch face to
        face; Gazebo's RRBot has no self-collision), MuJoCo's auto-reset on
        a non-finite acceleration disabled (a blow-up stays visible as NaN),
        ``nq = nv = 2``.

    Raises
    ------
    rrbot_lab.params.ParamsError
        One line naming the file, if it is missing, malformed, or lacks the
        two continuous joints ``joint1`` and ``joint2``.
    ValueError
        For a timestep that is not > 0 or an unknown integrator.
    """
    path = Path(urdf) if urdf is not None else urdf_path()
    timestep = _positive("timestep", timestep)
    try:
        st = path.stat()
    except OSError:
        raise ParamsError(f"URDF not found: {path}") from None
    # parse + compile once per file version and options; every caller gets its own copy
    model = _compiled(str(path.resolve()), st.st_mtime_ns, st.st_size, timestep,
                      bool(without_sensor_links), integrator)
    return copy.copy(model)


@functools.lru_cache(maxsize=16)
def _compiled(path: str, mtime_ns: int, size: int, timestep: float, without_sensor_links: bool,
              integrator: str) -> mujoco.MjModel:
    spec = load_mujoco_spec(path, timestep=timestep, without_sensor_links=without_sensor_links,
                            integrator=integrator)
    return compile_spec(spec, path)


def _floats_or_nan(value) -> np.ndarray:
    """``value`` as a 1-D float array, or [nan] when it is not numbers (to fail validation)."""
    if isinstance(value, str):
        return np.array([math.nan])
    try:
        return np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    except (TypeError, ValueError):
        return np.array([math.nan])


def _noise_scales(noise_std: float | Sequence[float]) -> tuple[float, float]:
    """(σ_q rad, σ_dq rad/s) from one σ or a pair (see the module docstring)."""
    vals = _floats_or_nan(noise_std)
    if vals.size == 1:
        vals = np.array([vals[0], VELOCITY_NOISE_SCALE * vals[0]])
    if vals.size != 2 or not np.all(np.isfinite(vals)) or np.any(vals < 0):
        raise ValueError(f"noise_std={noise_std!r} must be one number >= 0 (rad) or a pair "
                         "(rad, rad/s) of numbers >= 0")
    return float(vals[0]), float(vals[1])


def _torque_limit(limit: float | Sequence[float] | None) -> np.ndarray | None:
    if limit is None:
        return None
    vals = _floats_or_nan(limit)
    if vals.size == 1:
        vals = np.repeat(vals, 2)
    if vals.size != 2 or not np.all(np.isfinite(vals)) or np.any(vals <= 0):
        raise ValueError(f"torque_limit={limit!r} must be None, one number > 0 or a pair "
                         "(tau1_max, tau2_max) of numbers > 0 in N·m")
    return vals


@dataclass(frozen=True)
class _EffortJob:
    """One /gazebo/apply_joint_effort request, in physics-step indices."""

    dof: int
    effort: float  # N·m
    first: int  # first step it acts on
    last: int | None  # last step it acts on; None = forever (duration < 0)


class PhysicsRobot:
    """The simulated RRBot with Gazebo + ros_control's effort interface.

    A ROS node wraps exactly this object, so its API is the contract:

    ==========================================  ====================================
    ``time``                                    sim time, s (steps × timestep)
    ``reset()``                                 Gazebo ``reset_simulation``
    ``set_configuration(positions)``            Gazebo ``set_model_configuration``
    ``set_state(x)``                            positions *and* velocities (initial states)
    ``set_command(u)``                          effort controllers' command (held)
    ``apply_joint_effort(j, e, start, dur)``    Gazebo ``apply_joint_effort``
    ``clear_joint_forces(j)``                   Gazebo ``clear_joint_forces``
    ``step(n)``                                 n physics steps
    ``joint_state()``                           one ``/joint_states`` sample
    ``measure(positions_only)``                 a controller's y (noisy like joint_state)
    ``state``                                   the true x (4,), never noisy
    ==========================================  ====================================

    Parameters
    ----------
    urdf : str or Path, optional
        Robot description; default the project's URDF (all links, as Gazebo
        loads it).
    timestep : float
        Physics step, s.
    noise_std : float or (float, float)
        Measurement noise of :meth:`joint_state`: σ in rad (velocities get
        10 s⁻¹ · σ), or (σ_q rad, σ_dq rad/s). 0 = exact measurements.
    seed : int, optional
        Seed of the noise generator (re-applied by :meth:`reset`).
    torque_limit : float or (float, float), optional
        Clip commands to ±limit N·m (the CLI's ``--saturate``). None (default):
        commands are applied unclipped, as in the course; the bound is only
        reported (:attr:`torque_limit`, and ``n_clipped``/``max_abs_command``
        in a :class:`SimResult`'s ``meta``).
    integrator : str
        MuJoCo integrator (default ``euler``; see :func:`load_mujoco_model`).

    Notes
    -----
    Every physics step applies ``command + active extra efforts`` through
    ``qfrc_applied``; between changes of that sum the steps run inside one
    ``mujoco.mj_step(m, d, nstep=k)`` call, with no Python work per step.
    The robot never offers its acceleration to a controller.
    """

    joint_names: tuple[str, str] = JOINT_NAMES

    def __init__(
        self,
        *,
        urdf: str | Path | None = None,
        timestep: float = 0.001,
        noise_std: float | Sequence[float] = 0.0,
        seed: int | None = None,
        torque_limit: float | Sequence[float] | None = None,
        integrator: str = "euler",
    ) -> None:
        self.urdf = Path(urdf) if urdf is not None else urdf_path()
        self.model = load_mujoco_model(self.urdf, timestep=timestep, integrator=integrator)
        self.data = mujoco.MjData(self.model)
        self.timestep = float(self.model.opt.timestep)  # s
        self.integrator = integrator
        self.noise_std = _noise_scales(noise_std)  # (rad, rad/s)
        self._noise = np.array([self.noise_std[0]] * 2 + [self.noise_std[1]] * 2)
        self._noisy = any(s > 0 for s in self.noise_std)
        self.seed = seed
        self._limit = _torque_limit(torque_limit)
        self._dof = {nm: int(self.model.joint(nm).dofadr[0]) for nm in JOINT_NAMES}
        self._qadr = [int(self.model.joint(nm).qposadr[0]) for nm in JOINT_NAMES]
        self._vadr = [self._dof[nm] for nm in JOINT_NAMES]
        # joint1, joint2 at qpos/qvel [0, 1]: the state is one concatenate (hot path)
        self._contiguous = self._qadr == [0, 1] and self._vadr == [0, 1]
        self.reset()

    # ----- properties -----------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Sim time, s (an integer count of steps times the timestep: no drift)."""
        return self._steps * self.timestep

    @property
    def state(self) -> np.ndarray:
        """True state x = [θ1, θ2, θ̇1, θ̇2] (rad, rad/s), shape (4,); positions unwrapped."""
        d = self.data
        if self._contiguous:
            return np.concatenate((d.qpos, d.qvel))
        return np.array([d.qpos[self._qadr[0]], d.qpos[self._qadr[1]],
                         d.qvel[self._vadr[0]], d.qvel[self._vadr[1]]])

    @property
    def command(self) -> np.ndarray:
        """The held torque command (after clipping, if any), shape (2,), N·m."""
        return self._command.copy()

    @property
    def torque_limit(self) -> tuple[float, float] | None:
        """The ±bound applied to commands, N·m, or None when commands are not clipped."""
        return None if self._limit is None else (float(self._limit[0]), float(self._limit[1]))

    # ----- Gazebo services ------------------------------------------------------------------
    def reset(self) -> None:
        """Back to t = 0, arm upright at rest, command 0, no extra efforts, noise re-seeded."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        self._steps = 0
        self._command = np.zeros(2)
        self._applied = np.zeros(2)  # torque of the last physics step, N·m
        self._jobs: list[_EffortJob] = []
        self._rng = np.random.default_rng(self.seed)

    def set_configuration(self, positions: Sequence[float] | Mapping[str, float]) -> None:
        """Set joint positions and zero all joint velocities (Gazebo's set_model_configuration).

        Parameters
        ----------
        positions : sequence of 2 floats, or dict joint name -> float
            Joint angles, rad. A dict may name a subset of ``joint_names``;
            unnamed joints keep their position. Time, command and extra
            efforts are unchanged.
        """
        d = self.data
        if isinstance(positions, Mapping):
            unknown = set(positions) - set(JOINT_NAMES)
            if unknown:
                raise ValueError(f"unknown joint(s) {sorted(unknown)}; valid: "
                                 f"{', '.join(JOINT_NAMES)}")
            items = [(self._qadr[JOINT_NAMES.index(k)], v) for k, v in positions.items()]
        else:
            vals = np.asarray(positions, dtype=float).ravel()
            if vals.size != 2:
                raise ValueError(f"positions must hold 2 joint angles (rad), got {positions!r}")
            items = list(zip(self._qadr, vals.tolist()))
        checked = []
        for adr, v in items:
            try:
                fv = float(v)
            except (TypeError, ValueError):
                fv = math.nan
            if not math.isfinite(fv):
                raise ValueError(f"joint position {v!r} must be a finite number (rad)")
            checked.append((adr, fv))
        for adr, fv in checked:
            d.qpos[adr] = fv
        d.qvel[:] = 0.0
        mujoco.mj_forward(self.model, d)

    def set_state(self, x: Sequence[float]) -> None:
        """Set positions and velocities, x = [θ1, θ2, θ̇1, θ̇2] (rad, rad/s): an initial state."""
        x = np.asarray(x, dtype=float).ravel()
        if x.size != 4 or not np.all(np.isfinite(x)):
            raise ValueError(f"x must be 4 finite numbers [θ1, θ2, θ̇1, θ̇2] (rad, rad/s), "
                             f"got {x.tolist()!r}")
        d = self.data
        d.qpos[self._qadr] = x[:2]
        d.qvel[self._vadr] = x[2:]
        mujoco.mj_forward(self.model, d)

    def set_command(self, u: Sequence[float]) -> np.ndarray:
        """Hold torques ``u`` (2,) N·m from now until the next command (zero-order hold).

        Clipped to ±``torque_limit`` only when a limit was given. Returns the
        command as it will be applied, shape (2,).
        """
        u = np.array(u, dtype=float).ravel()  # a copy: the caller may reuse its array
        if u.size != 2 or not (math.isfinite(u[0]) and math.isfinite(u[1])):
            raise ValueError(f"command must be 2 finite torques [tau1, tau2] in N·m, "
                             f"got {u.tolist()!r}")
        if self._limit is not None:
            u = np.clip(u, -self._limit, self._limit)
        self._command = u
        return u

    def apply_joint_effort(self, joint: str, effort: float, start_time: float = 0.0,
                           duration: float = -1.0) -> None:
        """Add ``effort`` (N·m) on ``joint`` over [start, start + duration] (Gazebo semantics).

        As /gazebo/apply_joint_effort: the effort adds to the command (and to
        other efforts on the joint); a start in the past means now; a negative
        duration means until :meth:`clear_joint_forces`. It is not clipped.
        """
        if joint not in self._dof:
            raise ValueError(f"unknown joint {joint!r}; valid: {', '.join(JOINT_NAMES)}")
        vals = [float(effort), float(start_time), float(duration)]
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"effort={effort!r}, start_time={start_time!r}, "
                             f"duration={duration!r} must be finite numbers (N·m, s, s)")
        h = self.timestep
        # step i acts over [i h, (i + 1) h); it gets the effort when start <= i h <= end
        first = max(self._steps, math.ceil(vals[1] / h - 1e-9))
        last = None if vals[2] < 0 else math.floor((first * h + vals[2]) / h + 1e-9)
        self._jobs.append(_EffortJob(self._dof[joint], vals[0], first, last))

    def clear_joint_forces(self, joint: str) -> None:
        """Remove every extra effort on ``joint`` (Gazebo's /gazebo/clear_joint_forces)."""
        if joint not in self._dof:
            raise ValueError(f"unknown joint {joint!r}; valid: {', '.join(JOINT_NAMES)}")
        dof = self._dof[joint]
        self._jobs = [j for j in self._jobs if j.dof != dof]

    # ----- stepping and sensing -------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps (n × timestep seconds) under the held command."""
        if isinstance(n, bool) or int(n) != n or n < 0:
            raise ValueError(f"n={n!r} must be a whole number of steps >= 0")
        n = int(n)
        m, d = self.model, self.data
        if not self._jobs and n:
            # the common case: one held command, one mj_step call, no Python per step
            if self._contiguous:
                d.qfrc_applied[:] = self._command
            else:
                d.qfrc_applied[self._vadr] = self._command
            mujoco.mj_step(m, d, nstep=n)
            self._steps += n
            self._applied = self._command
            n = 0
        while n > 0:
            tau, k = self._torque_segment(n)
            d.qfrc_applied[self._vadr] = tau
            mujoco.mj_step(m, d, nstep=k)
            self._steps += k
            self._applied = tau
            n -= k
        if self._jobs:
            self._jobs = [j for j in self._jobs if j.last is None or j.last >= self._steps]

    def _torque_segment(self, n: int) -> tuple[np.ndarray, int]:
        """Total torque from the current step on, and for how many of the next n steps it holds."""
        if not self._jobs:
            return self._command, n
        i = self._steps
        tau = self._command.copy()
        until = i + n
        for j in self._jobs:
            if j.first <= i and (j.last is None or i <= j.last):
                tau[self._vadr.index(j.dof)] += j.effort
                if j.last is not None:
                    until = min(until, j.last + 1)
            elif j.first > i:
                until = min(until, j.first)
        return tau, until - i

    def joint_state(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """One ``/joint_states`` sample.

        Returns
        -------
        t : float
            Sim time stamp, s.
        q : ndarray, shape (2,)
            Unwrapped joint positions, rad (plus noise if configured).
        dq : ndarray, shape (2,)
            Joint velocities, rad/s (plus noise if configured).
        effort : ndarray, shape (2,)
            Total torque applied during the last physics step (command plus
            extra efforts), N·m; zero before the first step, as Gazebo's
            ``Joint::GetForce``.
        """
        x = self.state
        if self._noisy:
            x = x + self._noise * self._rng.standard_normal(4)
        return self.time, x[:2], x[2:], np.array(self._applied, dtype=float)

    def measure(self, positions_only: bool = False) -> np.ndarray:
        """What a controller sees: [q, q̇] (4,) or q (2,), noisy if configured."""
        return self._measured(self.state, positions_only)

    def _measured(self, x: np.ndarray, positions_only: bool) -> np.ndarray:
        if self._noisy:
            x = x + self._noise * self._rng.standard_normal(4)
        return x[:2] if positions_only else x


def simulate_physics(
    controller: Controller,
    *,
    x0,
    duration: float,
    rate_hz: float = 50.0,
    timestep: float = 0.001,
    noise_std: float | Sequence[float] = 0.0,
    seed: int | None = 0,
    torque_limit: float | Sequence[float] | None = None,
    reference: Callable[[float], tuple] | None = None,
    progress: Callable[[float], None] | None = None,
    urdf: str | Path | None = None,
    integrator: str = "euler",
) -> SimResult:
    """Run ``controller`` on the physics robot, sampled at ``rate_hz`` (like the course's Gazebo).

    At each sample k (t = k / rate_hz): measure y (positions only when
    ``controller.measures == "positions"``, noisy if configured), compute
    ``u = controller(t, y)``, hold it for 1 / rate_hz of physics steps, then
    ``controller.advance(t, y, u, 1 / rate_hz)`` with ``ddq=None`` (the robot
    never reveals its acceleration).

    Parameters
    ----------
    controller : Controller
        Reset before the run; the same object runs on the model backend.
    x0 : array_like, shape (4,)
        Initial state (rad, rad/s).
    duration : float
        Simulated time, s.
    rate_hz : float
        Joint-state and control rate, Hz; 1 / rate_hz must be a whole number
        of physics steps.
    timestep : float
        Physics step, s.
    noise_std, seed
        Measurement noise (see :class:`PhysicsRobot`) and its seed.
    torque_limit : float or (float, float), optional
        Clip torques to ±limit (``--saturate``); else unclipped.
    reference : callable, optional
        ``reference(t) -> (q_d, dq_d, ddq_d)`` logged as signals ``q_d``, ``dq_d``.
    progress : callable, optional
        Called with the fraction done (0…1).
    urdf : str or Path, optional
        Robot description (default the project's URDF).
    integrator : str
        MuJoCo integrator (default ``euler``).

    Returns
    -------
    SimResult
        ``backend="physics"``, ``plant="urdf"``; ``x`` is the true state and
        ``u`` the applied (clipped) torque at the sample times. Signals: ``z``
        (controller state, if any), ``q_d``/``dq_d``, ``y`` (the noisy
        measurement, when noise is on) and the controller's ``signals``.
        ``status`` is ``diverged at t=… s`` if |state| > 1e4 or non-finite
        (the run stops there). ``meta`` holds the timestep, rate, integrator,
        ``torque_limit``, ``max_abs_command`` (before clipping) and ``n_clipped``.
    """
    duration = _positive("duration", duration)
    rate_hz = _positive("rate_hz", rate_hz)
    robot = PhysicsRobot(urdf=urdf, timestep=timestep, noise_std=noise_std, seed=seed,
                         torque_limit=torque_limit, integrator=integrator)
    h = robot.timestep
    k = round(1.0 / (rate_hz * h))
    if k < 1 or abs(k * h * rate_hz - 1.0) > 1e-9:
        raise ValueError(f"rate_hz={rate_hz!r} must divide the physics rate {1 / h:g} Hz into "
                         f"whole steps (e.g. 50, 100, 500, {1 / h:g})")
    dt = k * h  # s, sample period
    robot.set_state(x0)
    controller.reset()
    nz = controller.n_state
    positions_only = controller.measures == "positions"
    # a controller that logs nothing needs no per-sample signals() call (hot path)
    logs = type(controller).signals is not Controller.signals
    advances = nz > 0 or type(controller).advance is not Controller.advance
    n = int(round(duration * rate_hz)) + 1
    X = np.empty((n, 4))
    U = np.empty((n, 2))
    Z = np.empty((n, nz))
    Y = np.empty((n, 2 if positions_only else 4)) if robot._noisy else None
    logged: list[dict] = []
    raw_max = np.zeros(2)
    n_clipped = 0
    limit = robot._limit
    status = "ok"
    lim_x = DIVERGENCE_LIMIT
    report_every = max(1, n // 50)
    m = 0  # samples recorded
    for i in range(n):
        t = i * dt
        x = robot.state
        a, b, c, e = x.tolist()
        # NaN fails every comparison, so it counts as diverged too
        if not (abs(a) <= lim_x and abs(b) <= lim_x and abs(c) <= lim_x and abs(e) <= lim_x):
            status = f"diverged at t={t:.3f} s (|state| > {DIVERGENCE_LIMIT:g})"
            break
        y = robot._measured(x, positions_only)
        z = controller.state
        u = np.asarray(controller(t, y), dtype=float).ravel()
        if u.size != 2 or not (math.isfinite(u[0]) and math.isfinite(u[1])):
            status = f"diverged at t={t:.3f} s (controller returned torque {u.tolist()!r})"
            break
        if limit is not None:
            raw = np.abs(u)
            raw_max = np.maximum(raw_max, raw)
            n_clipped += int((raw > limit).any())
        applied = robot.set_command(u)
        X[i] = x
        U[i] = applied
        if Y is not None:
            Y[i] = y
        if nz:
            Z[i] = z
        if logs:
            logged.append(controller.signals(t, y, z))
        m = i + 1
        if progress is not None and i % report_every == 0:
            progress(i / (n - 1) if n > 1 else 1.0)
        if m == n:
            break
        robot.step(k)
        if advances:
            controller.advance(t, y, applied, dt)
    if progress is not None:
        progress(1.0)
    t = np.arange(m) * dt
    if limit is None:
        raw_max = np.abs(U[:m]).max(axis=0) if m else np.zeros(2)
    signals: dict[str, np.ndarray] = {}
    if nz:
        signals["z"] = Z[:m]
    if reference is not None:
        refs = [reference(ti) for ti in t]
        signals["q_d"] = np.array([r[0] for r in refs]).reshape(m, -1)
        signals["dq_d"] = np.array([r[1] for r in refs]).reshape(m, -1)
    if Y is not None:
        signals["y"] = Y[:m]
    for key in logged[0] if logged else {}:
        signals[key] = np.array([e[key] for e in logged])
    return SimResult(
        t=t, x=X[:m], u=U[:m], backend="physics", plant="urdf", signals=signals, status=status,
        meta={"timestep": h, "rate_hz": rate_hz, "steps_per_sample": k, "integrator": integrator,
              "noise_std": list(robot.noise_std), "seed": seed, "urdf": str(robot.urdf),
              "torque_limit": robot.torque_limit, "max_abs_command": raw_max.tolist(),
              "n_clipped": n_clipped},
    )
