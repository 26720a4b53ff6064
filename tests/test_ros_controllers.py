"""ros_control in ``rrbot ros`` (ros/controllers.py, ros/ros_control.py).

The PID against control_toolbox's update law worked by hand; the rest through
the wire: a real master, ``rrbot ros --controllers position`` (RTF 5) and the
controller_manager services called as the spawner and rqt do. The position
controllers' end pose is checked against the statics of the URDF computed here
with numpy (P·wrap(q_d − q) + τ_gravity(q) = 0: the rrbot_control gains have
no i_clamp, so the integral term is clamped to 0 and the P term alone holds the
arm against gravity).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_support import require_ros, ros, wait_until  # noqa: F401  (ros: fixture)
from urdf_fk import gravity_torques

DOCS = Path(__file__).resolve().parent.parent / "docs" / "reference" / "rrbot"


# ----- control_toolbox::Pid, by hand ----------------------------------------------------------
def test_pid_update_law_as_control_toolbox():
    from rrbot_lab.ros.controllers import Pid, PidGains

    g = PidGains.from_params({"p": 2.0, "i": 3.0, "d": 0.5, "i_clamp": 0.05}, where="/x/pid")
    assert (g.i_min, g.i_max, g.antiwindup) == (-0.05, 0.05, False)
    pid = Pid(g)
    h = 0.001
    # first update after reset(): the previous error counts as 0 (valid), so ė = e / h
    u = pid.compute(0.2, h)
    i_term = min(3.0 * (h * 0.2), 0.05)
    assert u == pytest.approx(2 * 0.2 + i_term + 0.5 * 0.2 / h, rel=1e-15)
    u = pid.compute(0.1, h)
    i_term = min(3.0 * (h * 0.3), 0.05)
    assert u == pytest.approx(2 * 0.1 + i_term + 0.5 * (0.1 - 0.2) / h, rel=1e-15)
    for _ in range(1000):  # the integral term saturates at i_clamp, its state does not
        u = pid.compute(1.0, h)
    assert u == pytest.approx(2.0 + 0.05, rel=1e-12) and pid.i_error > 1.0
    # antiwindup: the state is clamped to i_max / i instead
    aw = Pid(PidGains.from_params({"p": 0, "i": 4.0, "i_clamp": 2.0, "antiwindup": True},
                                  where="/x"))
    for _ in range(2000):
        aw.compute(1.0, h)
    assert aw.i_error == pytest.approx(0.5) and aw.compute(1.0, h) == pytest.approx(2.0)
    # rrbot_control's gains: i = 0.01 but no i_clamp, so no integral action at all
    rb = Pid(PidGains.from_params({"p": 100.0, "i": 0.01, "d": 10.0}, where="/x"))
    rb.compute(0.3, h)
    assert rb.compute(0.3, h) == pytest.approx(100 * 0.3, rel=1e-15)
    assert pid.compute(float("nan"), h) == 0.0 and pid.compute(1.0, 0.0) == 0.0
    with pytest.raises(ValueError, match="No p gain"):
        PidGains.from_params({"i": 1.0}, where="/rrbot/c/pid")


def test_wrapping_as_angles():
    from rrbot_lab.ros.controllers import normalize_angle, shortest_angular_distance

    assert normalize_angle(math.pi) == pytest.approx(math.pi)
    assert normalize_angle(-math.pi) == pytest.approx(math.pi)  # (−π, π]
    assert shortest_angular_distance(0.1, 0.1 + 4 * math.pi + 0.2) == pytest.approx(0.2)
    assert shortest_angular_distance(3.0, -3.0) == pytest.approx(2 * math.pi - 6.0)


def test_shipped_gains_are_rrbot_controls():
    from rrbot_lab.ros.ros_control import controller_params

    ref = yaml.safe_load((DOCS / "rrbot_control.yaml").read_text())["rrbot"]
    ours = controller_params()["rrbot"]
    for name, params in ref.items():
        assert ours[name] == params  # the course's file, unchanged
    effort = yaml.safe_load((DOCS / "rrbot_control_effort.yaml").read_text())["rrbot"]
    assert {k: v for k, v in ours.items() if "effort" in k} == \
        {k: v for k, v in effort.items() if "effort" in k}


# ----- over ROS -----------------------------------------------------------------------------
pytestmark = [pytest.mark.filterwarnings("ignore::DeprecationWarning:rospy")]


@pytest.fixture(scope="module")
def sim(ros):  # noqa: F811
    require_ros()
    proc = ros.start_sim("--rtf", "5", "--controllers", "position", "--no-camera",
                         "--no-laser", "--no-tf")
    from rrbot_lab.ros import msgs

    cm = msgs.import_controller_manager_msgs()[1]
    ros.rospy.wait_for_service("/rrbot/controller_manager/switch_controller", timeout=20)
    yield proc, cm
    ros.stop_sim()


def _cm(ros, cm, service, **kw):  # noqa: F811
    proxy = ros.rospy.ServiceProxy(f"/rrbot/controller_manager/{service}",
                                   getattr(cm, "".join(p.title() for p in service.split("_"))))
    return proxy(**kw)


def _states(ros, cm):  # noqa: F811
    return {c.name: c.state for c in _cm(ros, cm, "list_controllers").controller}


def _publish(ros, topic, value):  # noqa: F811
    from std_msgs.msg import Float64

    pub = ros.rospy.Publisher(topic, Float64, queue_size=10, latch=True)
    wait_until(lambda: pub.get_num_connections() >= 1, 10, f"{topic} connection")
    pub.publish(value)
    return pub


def _joint_state(ros):  # noqa: F811
    p = [ros.call("get_joint_properties", ros.gz.GetJointProperties, joint_name=j)
         for j in ("joint1", "joint2")]
    return np.array([x.position[0] for x in p]), np.array([x.rate[0] for x in p])


def _run(ros, dt):  # noqa: F811
    t0 = ros.call("get_world_properties", ros.gz.GetWorldProperties).sim_time
    wait_until(lambda: ros.call("get_world_properties", ros.gz.GetWorldProperties).sim_time
               >= t0 + dt, 30, f"{dt} s of sim time")


@pytest.mark.ros
def test_list_controllers_as_rrbot_control_launch(ros, sim):  # noqa: F811
    _, cm = sim
    res = _cm(ros, cm, "list_controllers")
    by = {c.name: c for c in res.controller}
    assert {n: c.state for n, c in by.items()} == {
        "joint_state_controller": "running", "joint1_position_controller": "running",
        "joint2_position_controller": "running", "joint1_effort_controller": "initialized",
        "joint2_effort_controller": "initialized", "joint1_velocity_controller": "initialized",
        "joint2_velocity_controller": "initialized"}
    assert by["joint1_position_controller"].type == "effort_controllers/JointPositionController"
    res_ = by["joint2_position_controller"].claimed_resources[0]
    assert (res_.hardware_interface, list(res_.resources)) == (
        "hardware_interface::EffortJointInterface", ["joint2"])
    js = by["joint_state_controller"].claimed_resources[0]
    assert (js.hardware_interface, list(js.resources)) == (
        "hardware_interface::JointStateInterface", [])
    types = _cm(ros, cm, "list_controller_types")
    assert "effort_controllers/JointPositionController" in types.types
    assert set(types.base_classes) == {"controller_interface::ControllerBase"}


@pytest.mark.ros
def test_position_controllers_reach_the_pose_rrbot_control_gains_give(ros, sim):  # noqa: F811
    from scipy.optimize import fsolve

    ros.call("reset_simulation")
    qd = np.array([0.5, -0.3])
    # the second command one turn away: a continuous joint takes the shortest way
    pubs = [_publish(ros, "/rrbot/joint1_position_controller/command", qd[0]),
            _publish(ros, "/rrbot/joint2_position_controller/command", qd[1] + 2 * math.pi)]
    _run(ros, 6.0)
    q, dq = _joint_state(ros)
    p = 100.0  # rrbot_control.yaml
    want = fsolve(lambda x: p * (qd - x) + gravity_torques(*x), qd, xtol=1e-14)
    assert q == pytest.approx(want, abs=2e-5), (q, want)
    assert np.abs(q - qd).max() > 1e-3  # the P term alone leaves a gravity offset
    assert np.abs(dq).max() < 1e-3
    for pub in pubs:
        pub.unregister()


@pytest.mark.ros
def test_switch_between_effort_and_position_and_warn_once(ros, sim):  # noqa: F811
    proc, cm = sim
    names_e = ["joint1_effort_controller", "joint2_effort_controller"]
    names_p = ["joint1_position_controller", "joint2_position_controller"]
    # effort topics while the position controllers run: nothing happens, one warning
    pub = _publish(ros, "/rrbot/joint2_effort_controller/command", 2.0)
    for _ in range(3):
        pub.publish(2.0)
    wait_until(lambda: "joint2_effort_controller is initialized" in proc.stderr(), 10,
               "the not-running warning")
    # STRICT: a stopped controller cannot be stopped, a running one not started again
    assert not _cm(ros, cm, "switch_controller", start_controllers=[],
                   stop_controllers=names_e, strictness=2).ok
    assert not _cm(ros, cm, "switch_controller", start_controllers=names_p,
                   stop_controllers=[], strictness=2).ok
    assert _cm(ros, cm, "switch_controller", start_controllers=names_p, stop_controllers=[],
               strictness=1).ok  # BEST_EFFORT: restarts them (ros_control starts every request)
    # two controllers on one joint: resource conflict
    assert not _cm(ros, cm, "switch_controller", start_controllers=["joint1_effort_controller"],
                   stop_controllers=[], strictness=1).ok
    assert not _cm(ros, cm, "switch_controller", start_controllers=["nope"],
                   stop_controllers=[], strictness=2).ok
    # position → effort
    assert _cm(ros, cm, "switch_controller", start_controllers=names_e,
               stop_controllers=names_p, strictness=2).ok
    st = _states(ros, cm)
    assert [st[n] for n in names_e + names_p] == ["running"] * 2 + ["stopped"] * 2
    # the effort controller started at 0 (forward_command_controller::starting): a new
    # command acts; a constant 2 N·m on joint 2 of the hanging arm deflects it
    # m g r sin(Δθ2) = 2 → Δθ2 = asin(2 / 4.4) ≈ 27°
    ros.call("pause_physics")
    ros.set_configuration(math.pi, 0.0)
    ros.call("unpause_physics")
    pub.publish(2.0)
    wait_until(lambda: _joint_state(ros)[0][1] > 0.3, 30, "the effort to move joint 2")
    # once only: three more messages on a stopped position controller, one warning
    before = proc.stderr().count("joint1_position_controller is stopped")
    ppub = _publish(ros, "/rrbot/joint1_position_controller/command", 0.0)
    for _ in range(3):
        ppub.publish(0.0)
    wait_until(lambda: proc.stderr().count("joint1_position_controller is stopped") == before + 1,
               10, "one warning")
    _run(ros, 0.5)
    assert proc.stderr().count("joint1_position_controller is stopped") == before + 1
    assert proc.stderr().count("joint2_effort_controller is initialized") == 1
    # and back
    assert _cm(ros, cm, "switch_controller", start_controllers=names_p,
               stop_controllers=names_e, strictness=2).ok
    pub.publish(0.0)
    for p in (pub, ppub):
        p.unregister()


@pytest.mark.ros
def test_load_unload_and_a_velocity_controller(ros, sim):  # noqa: F811
    _, cm = sim
    assert not _cm(ros, cm, "unload_controller", name="joint1_position_controller").ok  # runs
    assert _cm(ros, cm, "unload_controller", name="joint2_velocity_controller").ok
    assert "joint2_velocity_controller" not in _states(ros, cm)
    assert _cm(ros, cm, "load_controller", name="joint2_velocity_controller").ok
    assert not _cm(ros, cm, "load_controller", name="joint2_velocity_controller").ok  # twice
    assert not _cm(ros, cm, "load_controller", name="no_such_controller").ok
    # a controller of one's own, configured on the parameter server first
    ros.rospy.set_param("/rrbot/soft_position_controller",
                        {"type": "effort_controllers/JointPositionController", "joint": "joint1",
                         "pid": {"p": 50.0, "d": 5.0}})
    assert _cm(ros, cm, "load_controller", name="soft_position_controller").ok
    assert _states(ros, cm)["soft_position_controller"] == "initialized"
    assert _cm(ros, cm, "unload_controller", name="soft_position_controller").ok
    ros.rospy.delete_param("/rrbot/soft_position_controller")  # the master outlives this sim
    # velocity control of joint 2 (PI, rrbot_control_more.yaml): 1 rad/s while gravity pulls
    # it back and forth (±4.4 N·m once per turn; the PI's |p + i/jω| ≈ 51 N·m·s at 1 rad/s
    # leaves ≈ ±0.09 rad/s), and on average over a whole turn exactly (the integral: no DC
    # error)
    assert _cm(ros, cm, "switch_controller", start_controllers=["joint2_velocity_controller"],
               stop_controllers=["joint2_position_controller"], strictness=2).ok
    try:
        pub = _publish(ros, "/rrbot/joint2_velocity_controller/command", 1.0)
        _run(ros, 3.0)

        def frozen():
            ros.call("pause_physics")
            t = ros.call("get_world_properties", ros.gz.GetWorldProperties).sim_time
            q, dq = _joint_state(ros)
            ros.call("unpause_physics")
            return t, q, dq

        t0, q0, dq0 = frozen()
        _run(ros, 2 * math.pi)
        t1, q1, dq1 = frozen()
        assert (q1[1] - q0[1]) / (t1 - t0) == pytest.approx(1.0, abs=0.01)
        assert abs(dq0[1] - 1.0) < 0.15 and abs(dq1[1] - 1.0) < 0.15
        pub.unregister()
    finally:
        assert _cm(ros, cm, "switch_controller",
                   start_controllers=["joint2_position_controller"],
                   stop_controllers=["joint2_velocity_controller"], strictness=2).ok
