"""Assignments 2 and 3's experiments and their design options, declared.

Light on purpose (no NumPy, SciPy or SymPy at import): ``rrbot --help``,
``rrbot list`` and the option parser read these declarations; the designs,
their defaults and why they are what they are live in :mod:`.stabilization`,
imported when an experiment first runs (:class:`~.base.Lazy`).
"""

from __future__ import annotations

import math

from .base import DesignError, Experiment, Lazy, Option, parse_floats, parse_matrix, parse_poles
from .registry import register

__all__ = ["A2_LQR", "A2_PLACE", "A3_OBSERVER", "DURATION", "X0", "X0_DEG", "X_HAT0_RULES",
           "parse_weight"]

X0_DEG = (30.0, 45.0, 0.0, 0.0)  # deg, deg/s (DESIGN.md)
X0 = tuple(math.radians(v) for v in X0_DEG)  # rad, rad/s
DURATION = 15.0  # s (DESIGN.md: regulation runs)
#: how a3's observer starts: x̂(0) from the first measurement, or zero
X_HAT0_RULES = ("measured", "zero")

_DESIGNS = f"{__package__}.stabilization"


# ----- option parsing -----------------------------------------------------------------------
def parse_weight(text: str, *, n: int, what: str):
    """A weight matrix from the command line: n diagonal entries or n² entries (row-major).

    ``10,10,1,1`` is diag(10, 10, 1, 1); ``1,-2,-2,4.1`` (n = 2) is
    [[1, −2], [−2, 4.1]].
    """
    import numpy as np

    vals = parse_floats(text, what=what)
    if vals.size == n:
        return np.diag(vals)
    if vals.size == n * n:
        return vals.reshape(n, n)
    raise DesignError(f"{what} needs {n} diagonal entries or {n * n} (a row-major {n}x{n} "
                      f"matrix), got {vals.size} ({text!r})")


def _parse_x_hat0(text: str) -> str:
    rule = str(text).strip().lower()
    if rule not in X_HAT0_RULES:
        raise DesignError(f"--x-hat0 must be one of {', '.join(X_HAT0_RULES)}, got {text!r}")
    return rule


POLES = Option("poles", "closed-loop poles of A − BK, 4 values, complex as -0.5+1.4j "
                        "(e.g. --poles -0.5+1.4j,-0.5-1.4j,-4.5+1.5j,-4.5-1.5j)",
               parse=lambda t: parse_poles(t, n=4, what="--poles"))
OBSERVER_POLES_OPT = Option("observer-poles", "observer poles of A − LC, 4 values "
                                              "(e.g. --observer-poles -30,-31,-32,-33)",
                            parse=lambda t: parse_poles(t, n=4, what="--observer-poles"))
Q_OPT = Option("Q", "LQR state weight: 4 diagonal entries or 16 (row-major 4x4), "
                    "e.g. 10,10,1,1",
               parse=lambda t: parse_weight(t, n=4, what="--Q"))
R_OPT = Option("R", "LQR input weight: 2 diagonal entries or 4 (row-major 2x2), "
                    "e.g. 1,-2,-2,4.1",
               parse=lambda t: parse_weight(t, n=2, what="--R"))
K_OPT = Option("K", "your own gain K (2x4), e.g. from MATLAB: '[a b c d; e f g h]' or a comma "
                    "list in row order; its closed-loop eigenvalues are reported",
               parse=lambda t: parse_matrix(t, shape=(2, 4), what="--K"))
L_OPT = Option("L", "your own observer gain L (4x2), '[a b; c d; e f; g h]' or a comma list "
                    "in row order", parse=lambda t: parse_matrix(t, shape=(4, 2), what="--L"))
X_HAT0_OPT = Option("x-hat0", "initial estimate: measured (q̂(0) = q(0), q̂̇(0) = 0; default) "
                              "or zero", parse=_parse_x_hat0)


# ----- the experiments ----------------------------------------------------------------------
_COMMON = {"kind": "regulation", "x0": X0, "duration": DURATION}

A2_PLACE = register(Experiment(
    id="a2-place", title="Pole placement", assignment=2, build=Lazy(_DESIGNS, "build_place"),
    options=(POLES, K_OPT), extra_metrics=Lazy(_DESIGNS, "loop_metrics"),
    summary="u = −K x with eig(A − BK) = {−0.5 ± 1.4j, −4.5 ± 1.5j} on the course model "
            "linearized upright, from (30°, 45°) at rest.",
    **_COMMON,
))
A2_LQR = register(Experiment(
    id="a2-lqr", title="LQR", assignment=2, build=Lazy(_DESIGNS, "build_lqr"),
    options=(Q_OPT, R_OPT, K_OPT), extra_metrics=Lazy(_DESIGNS, "loop_metrics"),
    summary="u = −K x, K = R⁻¹BᵀP from the continuous Riccati equation, Q = I and the coupled "
            "R = [[1, −2], [−2, 4.1]] (no diagonal R keeps |τ1| ≤ 20 N·m from this start).",
    **_COMMON,
))
A3_OBSERVER = register(Experiment(
    id="a3-observer", title="Observer-based output feedback", assignment=3,
    build=Lazy(_DESIGNS, "build_observer"),
    options=(POLES, Q_OPT, R_OPT, K_OPT, OBSERVER_POLES_OPT, L_OPT, X_HAT0_OPT),
    extra_metrics=Lazy(_DESIGNS, "observer_metrics"),
    extra_checks=Lazy(_DESIGNS, "observer_checks"),
    summary="Positions measured only (C = [I 0]): u = −K x̂, the a2-place K, with a full-state "
            "observer placed at {−30, −31, −32, −33}; x̂ must converge to x.",
    **_COMMON,
))
