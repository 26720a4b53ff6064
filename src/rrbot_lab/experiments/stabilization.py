"""Assignments 2 and 3: stabilize the upward equilibrium from (30°, 45°, 0, 0).

Each run lasts 15 s and is judged as a regulation run (DESIGN.md):
t_converge ≤ 10 s with 1° and 5°/s, |τ1| ≤ 20 N·m and |τ2| ≤ 10 N·m over the
whole run. Every gain is designed on the ``course`` model linearized at the
upward equilibrium (x = 0, u = 0), as students do; the physics robot is the
URDF (l1 = 0.9 m, joint damping 0.7 N·m·s/rad, sampled at 50 Hz).

===========  ===================================================  ===========================
id           controller                                           options
===========  ===================================================  ===========================
a2-place     u = −K x, eig(A − BK) placed                         ``--poles``
a2-lqr       u = −K x, K = R⁻¹BᵀP (CARE)                          ``--Q``, ``--R``
a3-observer  u = −K x̂, x̂ from the positions only (C = [I 0])      ``--poles`` or ``--Q``/``--R``,
                                                                  ``--observer-poles``,
                                                                  ``--x-hat0``
===========  ===================================================  ===========================

Why the defaults are what they are (measured with this module's defaults;
``tests/test_stabilization.py`` pins the numbers)

* The torque bound is the binding constraint. Just holding the arm at
  (30°, 45°) takes g(q0) = (11.4, 4.3) N·m, and the linearized gravity
  stiffness ∂g/∂q · q0 = (13.2, 5.8) N·m, so u(0) = −K x0 = −K_q q0 leaves
  little room above that.
* a2-place, poles −0.5 ± 1.4j, −4.5 ± 1.5j (1/s). With two inputs the gain
  for a pole set is not unique; the robust assignment (Kautsky-Nichols-Van
  Dooren / Tits-Yang, as MATLAB's and python-control's ``place``) picks the
  eigenvectors, and nearby pole sets can land on a very different K (with
  −1 ± 1.5j, −4.5 ± 1j: |τ1| = 33 N·m). This set sits inside a region where
  every neighbour (slow pair ±0.1 in real and ±0.2 in imaginary part, fast pair
  ±0.5 in both) gives the same kind of K and passes on both backends (worst
  neighbour: 92 % of the tightest limit). The slow pair is only
  lightly damped (ζ = 0.34) on purpose: the robot's joint damping, which the
  course model lacks, adds damping, and with a well-damped design it turns
  the slow pair into one very slow real pole (with −1 ± 1j, −1 ± 3j the
  linearized robot has a pole at −0.32 and converges only at 7.3 s; with
  these poles its slowest are −0.66 ± 0.14j).
* a2-lqr, Q = I₄, R = [[1, −2], [−2, 4.1]] (uᵀRu = (τ1 − 2τ2)² + 0.1 τ2²).
  We found *no* LQR with a diagonal R that meets the torque bounds from this
  start: over ~10⁴ random and optimized weights (diagonal R, diagonal or full
  Q) the smallest peak was |τ1| = 21.8 N·m (with R = I the minimum-energy
  limit Q → 0 starts at −K x0 = (−27.0, −10.2) N·m; the students' usual
  Q = diag(10, 10, 1, 1), R = I at (−26.8, −11.5)). That is the LQR's
  guaranteed gain-reduction margin at work: with R diagonal, each input
  channel tolerates its gain halved (Safonov & Athans, IEEE TAC 22(2), 1977),
  so the gain is at least about twice what holding the arm needs (a
  heuristic reading, not a proof). A coupled R moves that margin to other input
  directions: this R makes torque pairs along τ1 : τ2 = 2 : 1 (the corner of
  the bound box (20, 10) N·m, and close to the gravity torque at the start)
  cheap and everything else expensive. The arm then swings back as a whole,
  |τ| ≤ (14.0, 5.6) N·m. A nearly singular R (e.g. [[1, −1.5], [−1.5, 2.26]])
  gives gains above 100 N·m/rad along a direction that is cheap only at
  θ2 = 0: that loop diverges within 0.6 s.
* a3-observer, the a2-place poles for K, observer poles −30, −31, −32, −33
  (1/s, about 6× the fastest controller pole; Franklin, Powell & Emami-Naeini
  suggest 2-6×) and x̂(0) = [q(0), 0, 0]: the positions are measured, so the
  estimate starts at the reading taken at t = 0 (``--x-hat0 zero`` starts at
  0 instead: the estimate's peaking then asks for |τ1| = 114 N·m). The
  observer has to be this fast because its model, like the design, has no joint
  damping: on the robot its velocity estimate lags by an amount set by the
  mismatch, which a slow observer turns into a slow closed-loop pole (−0.14
  with observer poles near −16, converging at 13.5 s on the robot).

The check that x̂ → x (a3): at the end of the run |wrap(q̂ − q)| ≤ 0.1° and
|q̂̇ − q̇| ≤ 0.5°/s, a tenth of the convergence band the controller must
reach.

The experiments and their command-line options are declared in
:mod:`.spec_stabilization` (light, for ``rrbot --help`` and ``rrbot list``);
this module is their designs, imported when one first runs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control.linear import (
    ObserverDesign,
    ObserverFeedback,
    StateFeedback,
    StateFeedbackDesign,
    loop_eigenvalues,
    lqr,
    place,
    place_observer,
    position_output_matrix,
    upward_linearization,
)
from ..model.numeric import wrap
from ..params import ParamsError, RobotParams, get_params
from ..sim.result import SimResult
from .base import Check, DesignError
from .spec_stabilization import (
    A2_LQR,
    A2_PLACE,
    A3_OBSERVER,
    DURATION,
    X0,
    X0_DEG,
    X_HAT0_RULES,
    parse_weight,
)

__all__ = [
    "A2_LQR",
    "A2_PLACE",
    "A3_OBSERVER",
    "DURATION",
    "LQR_Q",
    "LQR_R",
    "OBSERVER_POLES",
    "PLACE_POLES",
    "X0",
    "X0_DEG",
    "X_HAT_TOL",
    "build_lqr",
    "build_observer",
    "build_place",
    "estimation_errors",
    "loop_metrics",
    "observer_checks",
    "observer_metrics",
    "parse_weight",
]

#: a2-place (and a3's K): closed-loop poles of A − BK, 1/s (module notes)
PLACE_POLES = (-0.5 + 1.4j, -0.5 - 1.4j, -4.5 + 1.5j, -4.5 - 1.5j)
#: a2-lqr state weight (x in rad, rad/s)
LQR_Q = np.eye(4)
#: a2-lqr input weight, 1/(N·m)²: uᵀRu = (τ1 − 2τ2)² + 0.1 τ2² (module notes)
LQR_R = np.array([[1.0, -2.0], [-2.0, 4.1]])
#: a3 observer poles, eig(A − LC), 1/s
OBSERVER_POLES = (-30.0, -31.0, -32.0, -33.0)
#: a3 "x̂ → x" tolerance at the end of the run: (position deg, velocity deg/s)
X_HAT_TOL = (0.1, 0.5)


# ----- design ---------------------------------------------------------------------------------
def _pairs(ev) -> list[list[float]]:
    """Complex numbers as [[re, im], ...] (the contract's eigenvalue form)."""
    return [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(ev, dtype=complex)]


def _linearization(params: RobotParams) -> tuple[np.ndarray, np.ndarray, dict]:
    A, B = upward_linearization(params)
    record = {"design_params": params.name,
              "linearized_at": "upward equilibrium x = 0, u = 0",
              "A": A.tolist(), "B": B.tolist()}
    return A, B, record


def _feedback_gain(A: np.ndarray, B: np.ndarray, options: dict, *,
                   allow_lqr: bool) -> tuple[StateFeedbackDesign, dict]:
    """K from ``--K`` as given, ``--poles`` (default PLACE_POLES) or, with ``--Q``/``--R``, LQR."""
    if "K" in options:
        others = sorted({"poles", "Q", "R"} & set(options))
        if others:
            raise DesignError(f"--K is the gain itself: drop {', '.join('--' + o for o in others)}")
        K = np.asarray(options["K"], dtype=float).reshape(2, 4)
        ev = np.linalg.eigvals(A - B @ K)
        d = StateFeedbackDesign(K=K, poles=ev, method="given")
        return d, {"state_feedback": "given", "K": K.tolist(),
                   "closed_loop_eigenvalues": _pairs(ev),
                   "closed_loop_stable": bool(np.all(ev.real < 0))}
    use_lqr = allow_lqr and ("Q" in options or "R" in options)
    if use_lqr and "poles" in options:
        raise DesignError("choose K by pole placement (--poles) or by LQR (--Q/--R), not both")
    if use_lqr:
        d = lqr(A, B, options.get("Q", LQR_Q), options.get("R", LQR_R))
        rec = {"state_feedback": "lqr", "Q": d.Q.tolist(), "R": d.R.tolist(), "P": d.P.tolist()}
    else:
        poles = options.get("poles", PLACE_POLES)
        d = place(A, B, poles)
        rec = {"state_feedback": "place", "poles": _pairs(np.ravel(poles))}
    rec.update({"K": d.K.tolist(), "closed_loop_eigenvalues": _pairs(d.poles)})
    return d, rec


def build_place(params: RobotParams, options: dict) -> tuple[StateFeedback, dict]:
    """a2-place: u = −K x with eig(A − BK) at ``--poles`` (default PLACE_POLES)."""
    A, B, record = _linearization(params)
    d, rec = _feedback_gain(A, B, options, allow_lqr=False)
    return StateFeedback(d.K), {"method": "place", **record, **rec}


def build_lqr(params: RobotParams, options: dict) -> tuple[StateFeedback, dict]:
    """a2-lqr: u = −K x, K = R⁻¹BᵀP (defaults LQR_Q, LQR_R)."""
    A, B, record = _linearization(params)
    weights = {"K": options["K"]} if "K" in options and not {"Q", "R"} & set(options) else \
        {**options, "Q": options.get("Q", LQR_Q), "R": options.get("R", LQR_R)}
    d, rec = _feedback_gain(A, B, weights, allow_lqr=True)
    return StateFeedback(d.K), {"method": "lqr", **record, **rec}


def build_observer(params: RobotParams, options: dict) -> tuple[ObserverFeedback, dict]:
    """a3-observer: u = −K x̂ with a full-state observer on the measured positions."""
    A, B, record = _linearization(params)
    d, rec = _feedback_gain(A, B, options, allow_lqr=True)
    C = position_output_matrix(2)
    if "L" in options:
        if "observer-poles" in options:
            raise DesignError("--L is the observer gain itself: drop --observer-poles")
        L = np.asarray(options["L"], dtype=float).reshape(4, 2)
        ev = np.linalg.eigvals(A - L @ C)
        o = ObserverDesign(L=L, poles=ev, C=C)
        obs_poles = ev
    else:
        obs_poles = options.get("observer-poles", OBSERVER_POLES)
        o = place_observer(A, C, obs_poles)
    rule = options.get("x-hat0", "measured")
    if rule not in X_HAT0_RULES:
        raise DesignError(f"x-hat0 must be one of {', '.join(X_HAT0_RULES)}, got {rule!r}")
    # "measured": x̂(0) from the first measurement the controller actually takes
    ctrl = ObserverFeedback(d.K, o.L, A, B, x_hat0=rule)
    return ctrl, {
        "method": "observer", **record, **rec,
        "C": C.tolist(), "observer_poles": _pairs(np.ravel(obs_poles)), "L": o.L.tolist(),
        "observer_eigenvalues": _pairs(o.poles),
        "x_hat0_rule": rule,
        "x_hat_tolerance": {"q_deg": X_HAT_TOL[0], "dq_deg_s": X_HAT_TOL[1]},
    }


# ----- metrics and checks -------------------------------------------------------------------
def estimation_errors(result: SimResult) -> np.ndarray | None:
    """x̂ − x per sample, shape (N, 4) (rad, rad/s; angles wrapped), or None without ``x_hat``."""
    xh = result.signals.get("x_hat")
    if xh is None or np.shape(xh) != np.shape(result.x) or len(result.x) == 0:
        return None
    e = np.array(xh, dtype=float) - result.x
    e[:, :2] = wrap(e[:, :2])
    return e


def loop_metrics(result: SimResult, design: dict) -> dict[str, Any]:
    """Eigenvalues of this run's plant, linearized at x = 0, under the controller used."""
    if "K" not in design:  # a user's controller: nothing to linearize
        return {}
    varied = result.meta.get("robot_params")
    try:
        plant = RobotParams(**varied) if varied else \
            get_params("gazebo" if result.plant == "urdf" else result.plant)
    except ParamsError:
        return {}
    Ap, Bp = upward_linearization(plant)
    observer = None
    if design.get("method") == "observer":
        observer = (np.array(design["A"]), np.array(design["B"]), np.array(design["L"]))
    timing = result.meta.get("timing") or {}
    rate = timing.get("rate_hz") if timing.get("mode") == "sampled" else None
    ev = loop_eigenvalues(Ap, Bp, np.array(design["K"]), observer=observer,
                          dt=None if rate is None else 1.0 / float(rate))
    where = f"{plant.name} parameters" + ("" if rate is None else
                                          f", sampled at {float(rate):g} Hz (zero-order hold)")
    return {"loop_eigenvalues": _pairs(ev), "loop_eigenvalues_plant": where}


def observer_metrics(result: SimResult, design: dict) -> dict[str, Any]:
    out = loop_metrics(result, design)
    e = estimation_errors(result)
    if e is None:
        return out
    norm = np.linalg.norm(e, axis=1)
    out.update({
        "estimation_error_max": float(np.max(norm)),
        "estimation_error_final": float(norm[-1]),
        "estimation_error_final_deg": np.degrees(np.abs(e[-1])).tolist(),
        "estimation_error_max_deg": np.degrees(np.max(np.abs(e), axis=0)).tolist(),
    })
    return out


def observer_checks(result: SimResult, design: dict) -> dict[str, Check]:
    """x̂ → x: the final estimation error within X_HAT_TOL (a tenth of the convergence band)."""
    e = estimation_errors(result)
    if e is None:  # nothing logged as x_hat: the spec cannot be shown met
        return {"x_hat_final_q_error_deg": Check(None, X_HAT_TOL[0], False),
                "x_hat_final_dq_error_deg_s": Check(None, X_HAT_TOL[1], False)}
    eq = float(np.degrees(np.max(np.abs(e[-1, :2]))))
    edq = float(np.degrees(np.max(np.abs(e[-1, 2:]))))
    ok = result.ok
    return {"x_hat_final_q_error_deg": Check(eq, X_HAT_TOL[0], ok and eq <= X_HAT_TOL[0]),
            "x_hat_final_dq_error_deg_s": Check(edq, X_HAT_TOL[1], ok and edq <= X_HAT_TOL[1])}
