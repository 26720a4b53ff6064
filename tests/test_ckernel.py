"""The compiled DP45 kernel against the pure-Python integrator (same method, two codes)."""

from __future__ import annotations

import numpy as np
import pytest

from rrbot_lab.control.base import ZeroController
from rrbot_lab.model import ckernel
from rrbot_lab.sim.model_backend import simulate_model

X0 = np.radians([30, 45, 0, 0])


@pytest.mark.parametrize("params", ["course", "gazebo"])
def test_compiled_and_python_integrators_agree(params):
    if ckernel.load() is None:
        pytest.skip("no C compiler: the compiled kernel is not built here")
    kw = dict(params=params, x0=X0, duration=3.0, rtol=1e-8, atol=1e-10)
    c = simulate_model(ZeroController(), **kw)
    py = simulate_model(ZeroController(), use_compiled=False, **kw)
    assert c.meta["integrator"] == "dp45-c" and py.meta["integrator"] == "dp45"
    # identical step sequence, identical arithmetic up to rounding and libm
    assert c.meta["n_steps"] == py.meta["n_steps"]
    np.testing.assert_allclose(c.x, py.x, atol=1e-9)


def test_compiled_kernel_stops_on_divergence():
    if ckernel.load() is None:
        pytest.skip("no C compiler: the compiled kernel is not built here")
    from rrbot_lab.model.numeric import RobotModel

    # a large constant torque spins the arm up past the divergence limit (1e4 rad/s)
    res = ckernel.integrate_constant_torque(RobotModel("course")._p, (5e4, 0.0), X0,
                                            np.linspace(0, 10, 1001), rtol=1e-6, atol=1e-9,
                                            max_step=0.01, limit=1e4)
    t, X, status, _ = res
    assert status.startswith("diverged at t=") and t[-1] < 10 and np.all(np.isfinite(X))
