"""A student's own controllers, run unchanged on every backend.

    rrbot run a2-place --controller examples/my_controller.py:MyStateFeedback
    rrbot run a2-place --backend physics --controller examples/my_controller.py:IntegralAction

A controller subclasses :class:`rrbot_lab.control.base.Controller`:
``output(t, y, z)`` returns the torques [τ1, τ2] (N·m) from the measurement
``y = [θ1, θ2, θ̇1, θ̇2]`` (rad, rad/s) and its own state ``z``; a stateful one
also gives ``initial_state()`` and ``derivative(t, y, z, u)`` (ż), which the
model backend integrates inside its ODE and the sampled backends step between
samples. Never change ``self`` inside ``output`` or ``derivative``.
"""

from __future__ import annotations

import numpy as np

from rrbot_lab.control.base import Controller
from rrbot_lab.control.linear import place, upward_linearization
from rrbot_lab.model.numeric import wrap


class MyStateFeedback(Controller):
    """u = −K x with K from pole placement on the design model's linearization."""

    def __init__(self, params):
        super().__init__()
        A, B = upward_linearization(params)
        self.K = place(A, B, [-0.5 + 1.4j, -0.5 - 1.4j, -4.5 + 1.5j, -4.5 - 1.5j]).K

    def output(self, t, y, z):
        x = np.array([wrap(y[0]), wrap(y[1]), y[2], y[3]])
        return -self.K @ x


class IntegralAction(MyStateFeedback):
    """The same law plus integral action on both joint angles: ż = wrap(q), u −= k_i z.

    A stateful example. With k_i = 0.2 N·m/(rad·s) it meets the spec on the model
    (t_converge 8.7 s) but not on the physics robot (11.2 s): the integrator adds a
    slow mode to an already lightly damped loop. Try other gains or poles.
    """

    ki = 0.2  # N·m/(rad·s)

    def initial_state(self):
        return np.zeros(2)

    def output(self, t, y, z):
        return super().output(t, y, z) - self.ki * z

    def derivative(self, t, y, z, u, ddq=None):
        return np.array([wrap(y[0]), wrap(y[1])])
