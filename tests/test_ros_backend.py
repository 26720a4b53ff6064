"""simulate_ros: the experiment's controller as its own ROS node process against `rrbot ros`."""

from __future__ import annotations

import importlib.util
import textwrap

import numpy as np
import pytest

from ros_support import require_ros

pytestmark = [pytest.mark.ros, pytest.mark.filterwarnings("ignore::DeprecationWarning:rospy")]

X0 = np.radians([30.0, 45.0, 0.0, 0.0])


@pytest.fixture(scope="module", autouse=True)
def _ros():
    require_ros()


@pytest.fixture(scope="module")
def K() -> np.ndarray:
    from rrbot_lab.control.linear import lqr, upward_linearization

    A, B = upward_linearization("course")
    return lqr(A, B, np.diag([10.0, 10, 1, 1]), np.eye(2)).K


@pytest.fixture(scope="module")
def lqr_run(K):
    from rrbot_lab.control.linear import StateFeedback
    from rrbot_lab.ros.backend import simulate_ros

    seen = []
    ref = lambda t: (np.zeros(2), np.zeros(2), np.zeros(2))  # noqa: E731
    res = simulate_ros(StateFeedback(K), x0=X0, duration=15.0, reference=ref,
                       progress=seen.append)
    return res, seen


def test_lqr_on_the_ros_backend_stabilizes_like_the_physics_backend(K, lqr_run):
    from rrbot_lab.control.linear import StateFeedback
    from rrbot_lab.sim.physics import simulate_physics

    res, seen = lqr_run
    assert res.status == "ok" and res.backend == "ros" and res.plant == "urdf"
    assert len(res.t) == 751 and res.t[-1] == pytest.approx(15.0)
    assert np.diff(res.t) == pytest.approx(0.02)
    assert res.x[0] == pytest.approx(X0, abs=1e-12)
    assert np.degrees(np.abs(res.x[-1])).max() < 0.01
    # the same law on the physics backend: in lockstep (the backend's default) the answer to
    # sample k acts from sample k, exactly as there, so the two agree to rounding (the same
    # MuJoCo steps, the same commands), whatever the load on the machine
    phys = simulate_physics(StateFeedback(K), x0=X0, duration=15.0)
    assert np.degrees(np.abs(res.x[:, :2] - phys.x[:, :2])).max() < 1e-6
    # each joint's torque held over interval k is the controller's answer −K y_m to a sample
    # m <= k: m = k when the answer beat the next sample, an older one when it came late (rare:
    # a loaded machine); never a value the controller did not send, never out of order
    sent = -(res.signals["y"] @ K.T)
    for j in range(2):
        m = [max((i for i in range(max(0, k - 5), k + 1)
                  if abs(res.u[k, j] - sent[i, j]) <= 1e-9), default=-1) for k in range(751)]
        first = next(k for k, mk in enumerate(m) if mk >= 0)
        assert all(res.u[k, j] == 0.0 for k in range(first))  # the zero before any answer
        assert min(m[first:]) >= 0 and all(b >= a for a, b in zip(m, m[1:]))
        assert np.mean(np.array(m) == np.arange(751)) > 0.99
    assert np.allclose(res.signals["y"], res.x, atol=1e-9)  # no sensor noise configured
    assert res.signals["q_d"].shape == (751, 2)
    assert res.meta["missed_samples"] == 0
    assert res.meta["rtf"] == 5.0
    assert seen[-1] == 1.0 and seen == sorted(seen)


STUDENT_FILE = '''
import numpy as np
from rrbot_lab.control.base import Controller


class IntegralLQR(Controller):
    """u = −K x − k_i z with ż = θ1 (a student's stateful controller, from a file)."""

    def __init__(self, K, ki):
        self.K = np.asarray(K, dtype=float)
        self.ki = float(ki)
        super().__init__()

    def initial_state(self):
        return np.zeros(1)

    def output(self, t, y, z):
        return -self.K @ y - np.array([self.ki * z[0], 0.0])

    def derivative(self, t, y, z, u, ddq=None):
        return np.array([y[0]])

    def signals(self, t, y, z):
        return {"integral": z[0]}
'''


def test_a_controller_from_a_users_file_runs_and_advances_its_state(K, tmp_path):
    from rrbot_lab.ros.backend import simulate_ros

    path = tmp_path / "my_controller.py"
    path.write_text(textwrap.dedent(STUDENT_FILE))
    # loaded the way `--controller FILE.py:Class` does: a module name nobody can import
    spec = importlib.util.spec_from_file_location("rrbot_user_controller_xyz", path)
    mod = importlib.util.module_from_spec(spec)
    import sys

    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    ctrl = mod.IntegralLQR(K, 2.0)
    res = simulate_ros(ctrl, x0=X0, duration=4.0, rtf=8.0)
    assert res.status == "ok", res.status
    z, y = res.signals["z"][:, 0], res.signals["y"]
    # advance() between samples: z_{k+1} = z_k + 0.02 s · θ1_k (y held over the sample)
    assert z[0] == 0.0
    assert np.allclose(np.diff(z), 0.02 * y[:-1, 0], atol=1e-9)
    assert np.allclose(res.signals["integral"], z)
    assert np.degrees(abs(res.x[-1, 0])) < 5.0


def test_bad_inputs_are_one_line_errors(K):
    from rrbot_lab.control.linear import StateFeedback
    from rrbot_lab.ros.backend import RosBackendError, simulate_ros

    with pytest.raises(RosBackendError, match="velocities .* must be 0 on the ros backend"):
        simulate_ros(StateFeedback(K), x0=[0.1, 0.2, 0.5, 0.0], duration=1.0)
    ctrl = StateFeedback(K)
    ctrl.hook = lambda t: t  # not picklable
    with pytest.raises(RosBackendError, match="cannot be sent to the controller process") as e:
        simulate_ros(ctrl, x0=X0, duration=1.0)
    assert "\n" not in str(e.value)
    with pytest.raises(RosBackendError, match="rate_hz=47"):
        simulate_ros(StateFeedback(K), x0=X0, duration=1.0, rate_hz=47.0)
    with pytest.raises(RosBackendError, match="rtf=0"):
        simulate_ros(StateFeedback(K), x0=X0, duration=1.0, rtf=0)


class Exploding:
    """A controller that raises at t ≥ 0.5 s (module level: picklable)."""

    measures = "state"
    n_state = 0
    state = np.zeros(0)

    def reset(self):
        pass

    def __call__(self, t, y):
        if t >= 0.5:
            raise RuntimeError("student bug")
        return np.zeros(2)

    def advance(self, t, y, u, dt, ddq=None):
        pass

    def signals(self, t, y, z):
        return {}


def test_a_failing_controller_ends_the_run_with_a_status():
    from rrbot_lab.ros.backend import simulate_ros

    res = simulate_ros(Exploding(), x0=X0, duration=3.0, rtf=8.0)
    assert res.status.startswith("controller failed at t=0.500 s: RuntimeError: student bug")
    assert res.t[-1] == pytest.approx(0.48)


def test_an_observer_controller_measures_positions_only(K):
    from rrbot_lab.control import linear
    from rrbot_lab.ros.backend import simulate_ros

    A, B = linear.upward_linearization("course")
    L = linear.place_observer(A, linear.position_output_matrix(), [-12, -13, -14, -15]).L
    # ObserverFeedback caches its per-dt matrix exponential with lru_cache: still sendable
    res = simulate_ros(linear.ObserverFeedback(K, L, A, B), x0=X0, duration=4.0, rtf=8.0)
    assert res.status == "ok", res.status
    assert res.signals["y"].shape == (201, 2)  # positions only reached the controller
    assert np.allclose(res.signals["y"], res.x[:, :2], atol=1e-9)
    assert np.abs(res.signals["x_hat"][-1] - res.x[-1]).max() < 0.01
    assert np.degrees(np.abs(res.x[-1, :2])).max() < 1.0
