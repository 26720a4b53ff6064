"""Assignments 4-6: tracking the cubic reference (180°, 90°) → (0, 0) in 10 s.

Every run starts at (200°, 125°, 0, 0), lasts 12 s (the reference holds its
final value after 10 s) and is judged as a tracking run (DESIGN.md):
t_converge ≤ 9 s with 2° and 10°/s, |τ1| ≤ 20 N·m, |τ2| ≤ 10 N·m.

=================  =========================================================  ========
id                 controller                                                 expected
=================  =========================================================  ========
a4-fl              computed torque with the exact (plant's own) model         pass
a5-nominal         computed torque with the nominal model (m̂, Î)             fail
a5-robust          + robust unit-vector term v_r = −ρ w/‖w‖                   pass
a5-robust-bl       + boundary layer of width φ                                pass
a6-nominal         Y(q, q̇, a) α̂ with α̂ frozen at 0.75 α                       fail
a6-adaptive        the same with the adaptation law α̂' = −Γ⁻¹ΦᵀBᵀPξ           pass
=================  =========================================================  ========

Why the defaults are what they are (measured, see ``tests/test_tracking_experiments.py``)

* Poles {−3, −3, −4, −4} (kp = 12 1/s², kd = 7 1/s per joint) for every
  experiment, so that the six runs differ only in the law under test.
* a5: the nominal model is exactly 0.75 × the course model (all of α scales
  with m and I), so η = −¼ (v + M⁻¹h). Its norm along the reference peaks at
  5.9 rad/s² (t ≈ 3.5 s, course) but stays ≤ 2.7 rad/s² after t = 6 s (≤ 2.5 on
  the physics robot). τ1 runs at 13.4 N·m from the nominal part alone at the
  gravity peak (t ≈ 5.5 s), and the unit-vector law's switching adds up to
  ρ ‖M̂ row 1‖ ≈ 1.8 ρ there: ρ ≲ 3.7 keeps |τ1| ≤ 20 N·m. ρ = 3.4 rad/s²
  bounds η for the final third of the run (sliding lost mid-way and regained
  well before 9 s), which is what the spec asks. A ρ that bounds η
  everywhere (8) converges within 1 s but chatters τ1 to 27.4 N·m (model) and
  28.1 N·m (physics robot).
* a5 Q = diag(100, 1000, 1, 10): position errors weigh 100× velocity errors,
  so the sliding surface BᵀPξ = 0 is ė = −6.25 e (with Q = I it is
  ė = −0.54 e, too slow to remove the initial 20°/35° error by 9 s); joint 2
  weighs 10× joint 1, which points the unit vector mostly along joint 2
  whenever joint 2 is off its surface and keeps the switching off joint 1,
  whose torque is the one near its bound (peak |τ1| on the physics robot
  18.9 N·m, against 19.7 N·m with equal joint weights).
* a5-robust-bl φ = 0.3 (units of w = BᵀPξ): inside the layer the robust term
  is extra PD action with gains ρ P/φ; its derivative gain on joint 2 is
  ρ · 6.67 s / φ ≈ 76 1/s, below the 2/Δt = 100 1/s limit of the 50 Hz
  sampled robot (φ = 0.1 already chatters there: 80 N·m/s of torque variation
  against 6.2 at φ = 0.3, ρ = 3.3).
* a6 Q = diag(100, 100, 1, 1), Γ = 100 I: through w = p12 e + p22 ė the
  adaptation acts on the error like an added stiffness ~ ‖Φ‖² p22/Γ and an
  integral action ~ ‖Φ‖² p12/Γ (Φ = M̂⁻¹Y, ‖Φ‖ up to ~50 mid-trajectory); the
  stiffness must stay well below the 50 Hz sampling limit (gravity entries
  Γ ≤ 1 make the physics robot's loop unstable: |τ| > 80 N·m with
  Γ = (1, 1, 1, 0.1, 0.1)), and the position weight makes the adaptation
  mostly integral action.
* a5-robust on the model backend is integrated at ode45's default relative
  tolerance (rtol 1e-3, atol 1e-5): the law is discontinuous on w = 0, so an
  error-controlled integrator must shrink its step to the tolerance at every
  crossing (cost ∝ 1/tol: 287 s measured at rtol 1e-6 with ρ = 8, Q = I); the
  checks are the same from rtol 1e-3 to 1e-4 (t_converge 7.53 s, max |τ1|
  18.50 N·m).

Known model-vs-robot discrepancy

* a4-fl assumes the exact model, so it is designed with the plant's own
  parameters by default (``Experiment.exact_model``): the course set on the
  model backend, the URDF's set on the physics robot. Designed with the course
  set (``--params course``, l1 = 1 m, no damping) on the physics
  robot (the URDF: l1 = 0.9 m, damping 0.7 N·m·s/rad) misses the deadline:
  the model mismatch acts as an acceleration disturbance of ~1-2 rad/s² that
  kp = 12 1/s² turns into a 12° error on joint 2 at t ≈ 7 s; it converges at
  10.86 s (torques within bounds). Mostly the joint spacing: with l1 = 0.9 m
  alone corrected it converges at 9.66 s, with the URDF's own parameters
  (``--params gazebo``) at 1.30 s. Faster poles do not rescue it within the
  torque bounds with margin ({−6, −6, −8, −8}: 8.58 s, τ2 6.3 N·m;
  {−10, −10, −12, −12} tracks but needs τ1 = 39 N·m). The robust and
  adaptive laws, designed for uncertainty, do track the robot.

The experiments and their command-line options are declared in
:mod:`.spec_tracking` (light, for ``rrbot --help`` and ``rrbot list``); this
module is their laws and reference, imported when one first runs.
"""

from __future__ import annotations

import numpy as np

from ..control.adaptive import (
    DEFAULT_ALPHA0_SCALE,
    DEFAULT_DELTA,
    DEFAULT_GAMMA,
    DEFAULT_Q_ADAPTIVE,
    AdaptiveInverseDynamics,
    adaptive_design,
)
from ..control.computed_torque import (
    DEFAULT_POLES,
    ComputedTorque,
    outer_loop,
)
from ..control.robust import (
    DEFAULT_PHI,
    DEFAULT_Q,
    DEFAULT_RHO,
    RobustInverseDynamics,
    robust_design,
)
from ..control.trajectory import course_reference
from ..params import RobotParams, get_params, nominal
from ..sim.result import SimResult
from .base import DesignError
from .spec_tracking import (
    A4_FL,
    A5_NOMINAL,
    A5_ROBUST,
    A5_ROBUST_BL,
    A6_ADAPTIVE,
    A6_NOMINAL,
    DURATION,
    X0_DEG,
)

__all__ = [
    "A4_FL",
    "A5_NOMINAL",
    "A5_ROBUST",
    "A5_ROBUST_BL",
    "A6_ADAPTIVE",
    "A6_NOMINAL",
    "A5_PHI",
    "A5_Q",
    "A5_RHO",
    "A6_GAMMA",
    "A6_Q",
    "DURATION",
    "REFERENCE",
    "X0_DEG",
    "adaptive_metrics",
    "reference",
    "robust_metrics",
]

#: the cubic (180°, 90°) → (0, 0) in 10 s (DESIGN.md)
REFERENCE = course_reference()

A5_RHO = DEFAULT_RHO  # rad/s², robust gain (module notes)
A5_PHI = DEFAULT_PHI  # boundary-layer width, units of w = BᵀPξ
A5_Q = DEFAULT_Q  # diagonal of the Lyapunov weight of a5: (100, 1000, 1, 10)
A6_Q = DEFAULT_Q_ADAPTIVE  # diagonal of the Lyapunov weight of a6: (100, 100, 1, 1)
A6_GAMMA = DEFAULT_GAMMA  # diagonal of Γ (the law uses Γ⁻¹): 100 each


def reference(t: float):
    """(q_d, q̇_d, q̈_d) of the course's cubic at t (s): REFERENCE(t)."""
    return REFERENCE(t)


def _poles(options: dict):
    return options.get("poles", DEFAULT_POLES)


def _model_record(p: RobotParams) -> dict:
    return {"controller_model": p.name, "alpha_model": list(p.alpha),
            "damping_compensated": [p.damping1, p.damping2]}


# ----- builds -------------------------------------------------------------------------------
def build_fl(params: RobotParams, options: dict):
    """a4-fl: computed torque with the design model."""
    outer = outer_loop(_poles(options))
    ctrl = ComputedTorque(params, REFERENCE, outer=outer)
    return ctrl, {**outer.as_dict(), **_model_record(params), "law": "computed torque"}


def build_fl_nominal(params: RobotParams, options: dict):
    """a5-nominal: computed torque with the nominal model (m̂ = 0.75 kg, Î = 0.063 kg·m²)."""
    outer = outer_loop(_poles(options))
    nom = nominal(params)
    ctrl = ComputedTorque(nom, REFERENCE, outer=outer)
    return ctrl, {**outer.as_dict(), **_model_record(nom), "mass": nom.m1, "inertia": nom.I1,
                  "law": "computed torque, nominal model"}


def _robust(params: RobotParams, options: dict, *, phi: float):
    design = robust_design(poles=_poles(options), Q=options.get("Q", A5_Q),
                           rho=options.get("rho", A5_RHO), phi=phi)
    nom = nominal(params)
    ctrl = RobustInverseDynamics(nom, REFERENCE, design=design)
    return ctrl, {**design.as_dict(), **_model_record(nom), "mass": nom.m1,
                  "inertia": nom.I1}


def build_robust(params: RobotParams, options: dict):
    """a5-robust: nominal inverse dynamics + unit-vector robust term (φ = 0)."""
    ctrl, design = _robust(params, options, phi=0.0)
    return ctrl, {**design, "law": "robust inverse dynamics (unit vector)"}


def build_robust_bl(params: RobotParams, options: dict):
    """a5-robust-bl: nominal inverse dynamics + robust term with a boundary layer."""
    ctrl, design = _robust(params, options, phi=options.get("phi", A5_PHI))
    if design["phi"] <= 0:
        raise DesignError("a5-robust-bl needs --phi > 0 (φ = 0 is a5-robust)")
    return ctrl, {**design, "law": "robust inverse dynamics, boundary layer"}


def _adaptive(params: RobotParams, options: dict, *, adapt: bool):
    alpha0 = DEFAULT_ALPHA0_SCALE * np.asarray(params.alpha)
    design = adaptive_design(alpha0=alpha0, poles=_poles(options), Q=options.get("Q", A6_Q),
                             Gamma=options.get("Gamma", A6_GAMMA), delta=DEFAULT_DELTA)
    ctrl = AdaptiveInverseDynamics(params, REFERENCE, design=design, adapt=adapt)
    rec = {**design.as_dict(), **_model_record(params), "adapt": adapt,
           "alpha0_scale": DEFAULT_ALPHA0_SCALE,
           "accel_estimate": ("exact q̈ from the model backend; on sampled backends the mean "
                              "acceleration (q̇_k − q̇_{k−1})/Δt over the last sample, with the "
                              "update integrated over that interval")}
    return ctrl, rec


def build_adaptive_nominal(params: RobotParams, options: dict):
    """a6-nominal: inverse dynamics with α̂ frozen at 0.75 α."""
    ctrl, design = _adaptive(params, options, adapt=False)
    return ctrl, {**design, "law": "inverse dynamics, α̂ = 0.75 α fixed"}


def build_adaptive(params: RobotParams, options: dict):
    """a6-adaptive: adaptive inverse dynamics."""
    ctrl, design = _adaptive(params, options, adapt=True)
    return ctrl, {**design, "law": "adaptive inverse dynamics"}


# ----- metrics beside the contract's ----------------------------------------------------------
def robust_metrics(result: SimResult, design: dict) -> dict:
    out: dict = {}
    if "v_r" in result.signals:
        vr = np.asarray(result.signals["v_r"])
        out["max_norm_v_r"] = float(np.max(np.hypot(vr[:, 0], vr[:, 1])))  # rad/s²
    if "w_norm" in result.signals:
        out["final_norm_w"] = float(np.asarray(result.signals["w_norm"])[-1])
    return out


def _true_alpha(result: SimResult) -> np.ndarray | None:
    plant = "gazebo" if result.plant == "urdf" else result.plant
    try:
        return np.asarray(get_params(plant).alpha)
    except Exception:  # noqa: BLE001 - a custom plant: no known α to compare with
        return None


def adaptive_metrics(result: SimResult, design: dict) -> dict:
    ah = result.signals.get("alpha_hat")
    if ah is None or len(ah) == 0:
        return {}
    ah = np.asarray(ah)
    out = {"alpha_hat_final": ah[-1].tolist(),
           "pd_margin_min": float(np.min(result.signals.get("pd_margin", [np.nan])))}
    alpha = _true_alpha(result)
    if alpha is not None:
        out["alpha_plant"] = alpha.tolist()
        out["alpha_hat_final_over_plant"] = (ah[-1] / alpha).tolist()
    return out
