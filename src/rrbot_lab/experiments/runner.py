"""Run one experiment on one backend and judge it against its spec (the JSON contract)."""

from __future__ import annotations

import importlib.util
import inspect
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..control.base import ControlDesignError, Controller
from ..model.numeric import RobotModel
from ..params import RobotParams, get_params
from ..sim import metrics
from ..sim.backends import simulate
from ..sim.result import SimResult
from .base import Check, DesignError, Experiment
from .registry import get

__all__ = ["RunOutcome", "judge", "load_user_controller", "run_experiment"]

#: relative energy drift allowed on the undamped model (integrator at rtol 1e-10)
ENERGY_DRIFT_LIMIT = 1e-6
#: energy rise allowed between samples on a damped plant, J (integration noise)
ENERGY_RISE_LIMIT = 1e-6


@dataclass(frozen=True)
class RunOutcome:
    """A finished run: the experiment, its trajectory and its report (the JSON object)."""

    experiment: Experiment
    result: SimResult
    design: dict
    report: dict = field(default_factory=dict)


def _json(v: Any) -> Any:
    """Plain JSON values: arrays to lists, complex to [re, im], NaN/inf to None."""
    if isinstance(v, dict):
        return {str(k): _json(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json(x) for x in v]
    if isinstance(v, np.ndarray):
        return _json(v.tolist())
    if isinstance(v, (complex, np.complexfloating)):
        return [_json(float(v.real)), _json(float(v.imag))]
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def load_user_controller(spec: str, params: RobotParams) -> Controller:
    """Instantiate ``FILE.py:ClassName`` (a student's controller).

    The class is built with ``params=`` (the design model's RobotParams) if
    its constructor takes it, else with no arguments.
    """
    path, _, cls_name = spec.rpartition(":")
    if not path or not cls_name:
        raise DesignError(f"--controller wants FILE.py:ClassName, got {spec!r}")
    file = Path(path)
    if not file.is_file():
        raise DesignError(f"--controller file not found: {file}")
    mod_name = f"rrbot_user_{file.stem}"
    spec_ = importlib.util.spec_from_file_location(mod_name, file)
    module = importlib.util.module_from_spec(spec_)
    sys.modules[mod_name] = module
    try:
        spec_.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 - the user's file: report, don't crash
        raise DesignError(f"--controller {file} failed to import: "
                          f"{type(exc).__name__}: {exc}") from None
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise DesignError(f"--controller: {file} has no class {cls_name!r}")
    takes_params = "params" in inspect.signature(cls).parameters
    ctrl = cls(params=params) if takes_params else cls()
    if not callable(getattr(ctrl, "output", None)) or not hasattr(ctrl, "reset"):
        raise DesignError(f"--controller {cls_name} must subclass rrbot_lab.control.base."
                          "Controller (reset(), output(t, y, z))")
    ctrl.__rrbot_source__ = str(file.resolve())
    return ctrl


def _energy_checks(E: np.ndarray, plant: RobotParams) -> dict[str, Check]:
    """Energy conserved (undamped plant) or non-increasing (damped), from E(t) of shape (N,)."""
    damped = plant.damping1 > 0 or plant.damping2 > 0
    if not damped:
        drift = float(np.max(np.abs(E - E[0])) / max(abs(E[0]), 1e-12))
        return {"energy_conserved": Check(drift, ENERGY_DRIFT_LIMIT, drift <= ENERGY_DRIFT_LIMIT)}
    rise = float(np.max(np.diff(E))) if E.size > 1 else 0.0
    return {"energy_decreasing": Check(rise, ENERGY_RISE_LIMIT, rise <= ENERGY_RISE_LIMIT)}


def judge(exp: Experiment, result: SimResult, design: dict, *,
          plant: RobotParams) -> tuple[dict[str, Check], dict[str, Any]]:
    """The spec checks (name -> Check) and metrics of a finished run (DESIGN.md)."""
    checks: dict[str, Check] = {
        "completed": Check(result.status, "ok", result.ok),
    }
    metrics_: dict[str, Any] = {}
    tau = metrics.max_abs_tau(result)
    if exp.kind == "passive":
        E = RobotModel(plant).total_energy(result.x)
        checks.update(_energy_checks(E, plant))
        metrics_["energy_J"] = [float(E[0]), float(E[-1])]
    else:
        tol = metrics.REGULATION_TOL if exp.kind == "regulation" else metrics.TRACKING_TOL
        limit = 10.0 if exp.kind == "regulation" else 9.0
        tc = metrics.t_converge(result, tol)
        checks["t_converge_s"] = Check(tc, limit, tc is not None and tc <= limit)
        b1, b2 = exp.torque_bounds
        checks["max_abs_tau1"] = Check(tau[0], b1, tau[0] <= b1)
        checks["max_abs_tau2"] = Check(tau[1], b2, tau[1] <= b2)
        metrics_["t_converge_s"] = tc
        metrics_["rms_error_deg"] = metrics.rms_error_deg(result)
        e, _ = metrics.tracking_errors(result)
        metrics_["final_error_deg"] = np.degrees(np.abs(e[-1])).tolist()
        metrics_["chattering_Nm_per_s"] = metrics.chattering(result)
    if exp.extra_checks is not None:
        checks.update(exp.extra_checks(result, design))
    if exp.extra_metrics is not None:
        metrics_.update(exp.extra_metrics(result, design))
    return checks, metrics_


def run_experiment(
    exp_id: str | Experiment,
    *,
    backend: str = "model",
    params: str | RobotParams | None = None,
    options: dict | None = None,
    controller: str | None = None,
    duration: float | None = None,
    progress: Callable[[float], None] | None = None,
    saturate: bool = False,
    rate_hz: float = 50.0,
    noise_std: float = 0.0,
    seed: int = 0,
    backend_options: dict | None = None,
) -> RunOutcome:
    """Design, run and judge one experiment.

    Parameters
    ----------
    exp_id : str or Experiment
        Experiment id (``a2-lqr`` …).
    backend : {"model", "physics", "ros"}
        Where to run it.
    params : str or RobotParams, optional
        The model the controller is designed with, and the model backend's plant.
        Default ``course`` (as students design), except for experiments that
        assume the exact model (``exact_model``), which on the physics and ROS
        robots default to the URDF's own set (``gazebo``).
    options : dict, optional
        Design options (``poles``, ``Q`` …), already parsed.
    controller : str, optional
        ``FILE.py:ClassName`` of a user's controller to run instead of the default.
    duration : float, optional
        Override the run length (s): short horizons for tests.
    saturate : bool
        Clip torques to the experiment's bounds (default: report, don't clip).

    Returns
    -------
    RunOutcome
        With ``report`` holding the contract's JSON object (``artifacts`` empty
        until the files are written).
    """
    exp = exp_id if isinstance(exp_id, Experiment) else get(exp_id)
    if params is None:
        params = "gazebo" if exp.exact_model and backend != "model" else "course"
    design_params = get_params(params)
    options = dict(options or {})
    unknown = set(options) - {o.name for o in exp.options}
    if unknown:
        valid = ", ".join(f"--{o.name}" for o in exp.options) or "none"
        raise DesignError(f"{exp.id} does not take {', '.join('--' + u for u in sorted(unknown))}"
                          f"; its design options: {valid}")
    try:
        ctrl, design = exp.build(design_params, options)
    except ControlDesignError as exc:  # any control law's design error: the user's one line
        raise DesignError(str(exc)) from None
    if controller:
        ctrl = load_user_controller(controller, design_params)
        design = {"controller": controller}
    plant = design_params if backend == "model" else get_params("gazebo")
    result = simulate(
        backend, ctrl, params=design_params, x0=exp.x0,
        duration=exp.duration if duration is None else duration,
        reference=exp.reference, progress=progress, rate_hz=rate_hz,
        torque_limit=exp.torque_bounds if saturate else None,
        noise_std=noise_std, seed=seed,
        **({**exp.model_options, **(backend_options or {})} if backend == "model"
           else dict(backend_options or {})),
    )
    checks, metrics_ = judge(exp, result, design, plant=plant)
    passed = all(c.passed for c in checks.values())
    report = {
        "experiment": exp.id,
        "title": exp.title,
        "assignment": exp.assignment,
        "backend": backend,
        "params": design_params.name,
        "plant": result.plant,
        "expected_to_pass": exp.expected_to_pass,
        "passed": passed,
        "met_expectation": passed == exp.expected_to_pass,
        "checks": {k: c.as_dict() for k, c in checks.items()},
        "design": design,
        "t_converge_s": metrics_.get("t_converge_s"),
        "max_abs_tau": metrics.max_abs_tau(result),
        "final_state": result.x[-1].tolist() if len(result.x) else None,
        "metrics": metrics_,
        "status": result.status,
        "duration_s": float(result.t[-1]) if len(result.t) else 0.0,
        "saturate": saturate,
        "rate_hz": None if backend == "model" else rate_hz,
        "artifacts": [],
    }
    return RunOutcome(experiment=exp, result=result, design=design, report=_json(report))
