"""The controller interface every backend runs (DESIGN.md, "Controller interface").

A controller is designed by a pure function (gains from a model) and run as a
small object::

    ctrl.reset()                 # back to the initial internal state
    u = ctrl(t, y)               # torques (2,) N·m from what the robot measures

``y`` is what the robot measures: ``[q1, q2, dq1, dq2]`` (``measures = "state"``)
or ``[q1, q2]`` only (``measures = "positions"``, the observer experiment).

Controllers with internal state ``z`` (an observer's x̂, an adaptive law's α̂)
expose it instead of hiding it, so that every backend can integrate it
correctly:

* ``output(t, y, z) -> u`` and ``derivative(t, y, z, u, ddq=None) -> ż`` are
  pure: the model backend integrates ``[x, z]`` in one ODE, and an
  adaptive-step solver may evaluate (and later reject) any trial point, so
  neither may mutate the object.
* ``advance(t, y, u, dt)`` moves ``self.state`` from t to t + dt on the
  sampled backends (physics robot, ROS), with the measurement and the command
  held over the interval, as a zero-order hold does.
* ``ddq`` is the joint acceleration when a backend knows it exactly (the
  model backend); sampled backends pass ``None`` and a controller that needs
  accelerations must estimate them from the measurements it gets.

A student's controller subclasses :class:`Controller` and overrides
``output`` (stateless) or also ``initial_state``/``derivative`` (stateful).
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np

__all__ = ["ControlDesignError", "Controller", "ZeroController", "rk4_advance"]


class ControlDesignError(ValueError):
    """A controller design that cannot be made (one line: what is wrong, what would work).

    Each control law's design errors subclass it; the experiment runner turns any
    of them into the one-line error a user sees.
    """


def rk4_advance(deriv, t: float, z: np.ndarray, dt: float, *, substeps: int = 1) -> np.ndarray:
    """Classical RK4 for ż = deriv(t, z) over [t, t + dt] in ``substeps`` steps."""
    h = dt / substeps
    for _ in range(substeps):
        k1 = deriv(t, z)
        k2 = deriv(t + h / 2, z + h / 2 * k1)
        k3 = deriv(t + h / 2, z + h / 2 * k2)
        k4 = deriv(t + h, z + h * k3)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
    return z


class Controller:
    """Base class: a stateless controller needs only :meth:`output`.

    Attributes
    ----------
    measures : {"state", "positions"}
        What ``y`` holds: ``[q, q̇]`` (4,) or ``[q]`` (2,).
    state : numpy.ndarray
        The internal state z (shape ``(n_state,)``; empty when stateless).
    needs_acceleration : bool
        True when ``derivative`` uses ``ddq`` (the model backend then passes
        the exact q̈; sampled backends pass None).
    """

    measures: ClassVar[Literal["state", "positions"]] = "state"
    needs_acceleration: ClassVar[bool] = False
    #: RK4 substeps per sample in :meth:`advance` (stiff observers want a few)
    advance_substeps: ClassVar[int] = 4

    def __init__(self) -> None:
        self.state = self.initial_state()

    # ----- what a controller defines --------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """Initial internal state z(0), shape (n_state,). Default: none."""
        return np.zeros(0)

    def output(self, t: float, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Torques u (2,) in N·m at time t from measurement y and state z. Pure."""
        raise NotImplementedError

    def derivative(self, t: float, y: np.ndarray, z: np.ndarray, u: np.ndarray,
                   ddq: np.ndarray | None = None) -> np.ndarray:
        """ż at time t given y, z, the applied torque u and (if known) q̈. Pure."""
        return np.zeros_like(z)

    def signals(self, t: float, y: np.ndarray, z: np.ndarray) -> dict[str, np.ndarray]:
        """Extra signals to log at each sample (name -> float or array), e.g. ``x_hat``. Pure."""
        return {}

    # ----- runtime (sampled backends) -------------------------------------------------------
    @property
    def n_state(self) -> int:
        """Length of the internal state."""
        return int(np.size(self.initial_state()))

    def reset(self) -> None:
        """Return the internal state to z(0)."""
        self.state = np.array(self.initial_state(), dtype=float)

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """Torques for measurement ``y`` at time ``t`` using the current state."""
        return np.asarray(self.output(t, np.asarray(y, dtype=float), self.state), dtype=float)

    def advance(self, t: float, y: np.ndarray, u: np.ndarray, dt: float,
                ddq: np.ndarray | None = None) -> None:
        """Move ``self.state`` from t to t + dt with y and u held (zero-order hold)."""
        if self.n_state == 0:
            return
        y = np.asarray(y, dtype=float)
        u = np.asarray(u, dtype=float)
        self.state = rk4_advance(lambda tt, z: self.derivative(tt, y, z, u, ddq), t,
                                 np.asarray(self.state, dtype=float), dt,
                                 substeps=self.advance_substeps)


class ZeroController(Controller):
    """u = 0: the passive robot (assignment 1)."""

    def output(self, t, y, z):  # noqa: D102
        return np.zeros(2)
