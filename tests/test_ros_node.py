"""`rrbot ros` through its wire interface: real master, real node, real client processes.

The simulator runs at RTF 5 here (these tests are not about timing; see
test_ros_timing.py for RTF 1). Clients are the system ``/usr/bin/python3``
(a student's script, ``rostopic``) or this test process as a rospy node.
"""

from __future__ import annotations

import importlib.util
import json
import math
import shutil
import time

import numpy as np
import pytest
import scipy.linalg as sla

from ros_support import deg, require_ros, ros, wait_until  # noqa: F401  (ros: fixture)

pytestmark = [pytest.mark.ros, pytest.mark.filterwarnings("ignore::DeprecationWarning:rospy")]


@pytest.fixture(scope="module", autouse=True)
def _ros():
    require_ros()

RTF = 5.0


@pytest.fixture(scope="module")
def sim(ros):  # noqa: F811
    # camera, laser and tf are test_ros_sensors.py's: off here, so the 2-core machine's load
    # does not decide whether a rospy client answers in time at RTF 5
    proc = ros.start_sim("--rtf", str(RTF), "--no-camera", "--no-laser", "--no-tf")
    yield proc
    ros.stop_sim()


@pytest.fixture
def fresh(ros, sim):  # noqa: F811
    """Each test starts from reset_simulation, zero commands, running physics."""
    for j in (1, 2):
        ros.publisher(j).publish(0.0)
    ros.call("reset_simulation")
    ros.call("unpause_physics")
    states = ros.states()
    yield states
    states.close()


def lqr_gain() -> np.ndarray:
    """LQR on the course model's upward linearization, Q = diag(10, 10, 1, 1), R = I."""
    from rrbot_lab.model.numeric import RobotModel

    A, B = RobotModel("course").jacobian(np.zeros(4), np.zeros(2))
    P = sla.solve_continuous_are(A, B, np.diag([10.0, 10, 1, 1]), np.eye(2))
    return np.linalg.solve(np.eye(2), B.T @ P)


# ----- the interface ------------------------------------------------------------------------
def test_parameters_topics_and_service_types(ros, sim):  # noqa: F811
    import rosgraph

    from rrbot_lab.params import urdf_path

    rospy = ros.rospy
    assert rospy.get_param("/use_sim_time") is True
    assert rospy.get_param("/robot_description") == urdf_path().read_text()
    master = rosgraph.Master("/rrbot_test")
    types = dict(master.getTopicTypes())
    assert types["/rrbot/joint_states"] == "sensor_msgs/JointState"
    assert types["/clock"] == "rosgraph_msgs/Clock"
    for j in (1, 2):
        assert types[f"/rrbot/joint{j}_effort_controller/command"] == "std_msgs/Float64"
    import rosservice

    want = {"set_model_configuration": "gazebo_msgs/SetModelConfiguration",
            "apply_joint_effort": "gazebo_msgs/ApplyJointEffort",
            "clear_joint_forces": "gazebo_msgs/JointRequest",
            "get_joint_properties": "gazebo_msgs/GetJointProperties",
            "pause_physics": "std_srvs/Empty", "unpause_physics": "std_srvs/Empty",
            "reset_simulation": "std_srvs/Empty", "reset_world": "std_srvs/Empty"}
    for name, typ in want.items():
        # as a client does: wait for the registration (seen once to lag the readiness
        # marker reset_world by a moment in a full run under load), then ask its type
        rospy.wait_for_service(f"/gazebo/{name}", timeout=10)
        assert rosservice.get_service_type(f"/gazebo/{name}") == typ


def test_joint_states_content(ros, fresh):  # noqa: F811
    t, q, dq, eff, _, names = fresh.latest()
    assert names == ["joint1", "joint2"]
    assert len(q) == len(dq) == len(eff) == 2
    msgs = fresh.snapshot()
    stamps = [m[0] for m in msgs]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))


# ----- a student's script -------------------------------------------------------------------
def test_student_lqr_script_balances_from_30_45(ros, fresh, tmp_path):  # noqa: F811
    K = lqr_gain()
    out = tmp_path / "lqr.json"
    script = importlib.util.find_spec("rrbot_lab.ros.example_client").origin
    client = ros.system_python(script, "--K", ",".join(f"{v:.10g}" for v in K.ravel()),
                               "--q0", "30,45", "--duration", "12", "--out", out, name="lqr")
    client.wait(timeout=60)
    assert client.popen.returncode == 0, client.stderr()
    log = json.loads(out.read_text())
    t, q, dq = np.array(log["t"]), np.array(log["q"]), np.array(log["dq"])
    assert np.degrees(q[0]) == pytest.approx([30, 45], abs=0.5)  # it started where it asked
    up = (np.degrees(np.abs(q)).max(axis=1) <= 1.0) & (np.degrees(np.abs(dq)).max(axis=1) <= 5)
    last_bad = np.flatnonzero(~up)
    t_conv = t[last_bad[-1] + 1] if last_bad.size else t[0]
    assert t_conv <= 10.0, f"upright only from t={t_conv:.2f} s of sim time"
    u = np.abs(np.array(log["u"]))
    # this LQR's largest torque is its first, −K x0 (26.8, 11.5 N·m): the 20/10 N·m bounds of
    # a2 cannot be met by any diagonal-weight LQR from (30°, 45°) (see the ros report)
    bound = np.abs(K @ np.radians([30, 45, 0, 0]))
    assert (u.max(axis=0) <= 1.1 * bound).all()


def test_rostopic_pub_moves_the_robot(ros, fresh):  # noqa: F811
    # hanging down is the stable equilibrium: a constant joint-2 torque tilts link 2
    ros.call("pause_physics")
    assert ros.set_configuration(math.pi, 0.0).success
    ros.call("unpause_physics")
    rest = fresh.wait_sim_time(1.0)
    rostopic = shutil.which("rostopic")
    pub = ros.system_python(rostopic, "pub", "-r", "20", "/rrbot/joint2_effort_controller/command",
                            "std_msgs/Float64", "data: 2.0", name="rostopic")
    try:
        wait_until(lambda: fresh.effort(1) == 2.0, 20, "effort 2.0 in joint_states")
        end = fresh.wait_sim_time(3.0)
    finally:
        pub.stop()
    # static deflection of link 2 under 2 N·m: m2 r2 g sin(Δθ2) = 2 → Δθ2 ≈ 27°
    d2 = deg(end[1][1] - rest[1][1])
    assert 15 < d2 < 40, f"joint 2 moved {d2:.1f}°"


# ----- services -----------------------------------------------------------------------------
def test_set_model_configuration_sets_positions_and_zeroes_velocities(ros, fresh):  # noqa: F811
    gz = ros.gz
    fresh.wait_sim_time(0.5)  # moving (falling from upright)
    ros.call("pause_physics")
    res = ros.set_configuration(0.3, -0.2)
    assert res.success, res.status_message
    for j, want in (("joint1", 0.3), ("joint2", -0.2)):
        p = ros.call("get_joint_properties", gz.GetJointProperties, joint_name=j)
        assert p.success and p.type == p.REVOLUTE
        assert p.position == pytest.approx([want], abs=1e-12)
        assert list(p.rate) == [0.0]
        assert p.damping == pytest.approx([0.7])
    # a joint not listed keeps its position
    res = ros.call("set_model_configuration", gz.SetModelConfiguration, model_name="rrbot",
                   joint_names=["joint2"], joint_positions=[0.1])
    assert res.success
    p1 = ros.call("get_joint_properties", gz.GetJointProperties, joint_name="joint1")
    assert p1.position == pytest.approx([0.3])
    ros.call("unpause_physics")


@pytest.mark.parametrize(("model", "names", "positions", "says"), [
    # gazebo_ros_api_plugin.cpp setModelConfiguration: its own two failures
    ("robot", ["joint1"], [0.1], "SetModelConfiguration: model does not exist"),
    ("rrbot", ["joint1", "joint2"], [0.1],
     "SetModelConfiguration: joint name and position list have different lengths"),
    # not Gazebo's (it would set NaN and blow up): refused, nothing set
    ("rrbot", ["joint1"], [math.nan], "not a finite number"),
])
def test_set_model_configuration_refuses_bad_requests(ros, fresh, model, names, positions,  # noqa: F811
                                                      says):
    res = ros.call("set_model_configuration", ros.gz.SetModelConfiguration, model_name=model,
                   joint_names=names, joint_positions=positions)
    assert res.success is False
    assert says in res.status_message and "\n" not in res.status_message
    after = ros.call("get_joint_properties", ros.gz.GetJointProperties, joint_name="joint1")
    assert after.position[0] != pytest.approx(0.1, abs=1e-6)  # nothing was applied


def test_set_model_configuration_unknown_and_scoped_joints_as_gazebo(ros, fresh):  # noqa: F811
    # Gazebo's JointController::SetJointPositions walks the model's joints and takes each one's
    # position under its name or its scoped name; other names are skipped and the call
    # succeeds (gazebo_ros_api_plugin.cpp answers "SetModelConfiguration: success")
    ros.call("pause_physics")
    try:
        res = ros.call("set_model_configuration", ros.gz.SetModelConfiguration,
                       model_name="rrbot",
                       joint_names=["elbow", "rrbot::joint2", "joint1", "rrbot::joint1"],
                       joint_positions=[9.0, -0.4, 0.25, 7.0])  # the bare name first
        assert res.success and res.status_message == "SetModelConfiguration: success"
        p1 = ros.call("get_joint_properties", ros.gz.GetJointProperties, joint_name="joint1")
        p2 = ros.call("get_joint_properties", ros.gz.GetJointProperties, joint_name="joint2")
        assert (p1.position[0], p2.position[0]) == (0.25, -0.4)
        wait_until(lambda: "has no joint [elbow]" in ros.sim.stderr(), 10, "the warning")
    finally:
        ros.call("unpause_physics")


def test_get_joint_properties_unknown_joint(ros, sim):  # noqa: F811
    res = ros.call("get_joint_properties", ros.gz.GetJointProperties, joint_name="joint9")
    assert res.success is False and "joint [joint9] not found" in res.status_message
    # Model::GetJoint matches the scoped name too (gazebo_ros_api_plugin asks each model)
    scoped = ros.call("get_joint_properties", ros.gz.GetJointProperties,
                      joint_name="rrbot::joint2")
    bare = ros.call("get_joint_properties", ros.gz.GetJointProperties, joint_name="joint2")
    assert scoped.success and scoped.type == bare.type and scoped.damping == bare.damping


def test_apply_joint_effort_adds_for_its_duration_then_clear(ros, fresh):  # noqa: F811
    gz = ros.gz
    rospy = ros.rospy
    res = ros.call("apply_joint_effort", gz.ApplyJointEffort, joint_name="joint1", effort=1.5,
                   start_time=rospy.Time(0), duration=rospy.Duration(0.5))
    assert res.success, res.status_message
    wait_until(lambda: fresh.effort(0) == 1.5, 10, "applied effort in joint_states")
    fresh.wait_sim_time(0.6)
    assert fresh.effort(0) == 0.0  # expired after 0.5 s of sim time
    # a continuous effort (duration < 0) stays until clear_joint_forces
    ros.call("apply_joint_effort", gz.ApplyJointEffort, joint_name="joint2", effort=-0.5,
             start_time=rospy.Time(0), duration=rospy.Duration(-1))
    ros.publisher(2).publish(1.0)  # adds to the effort controller's command
    wait_until(lambda: fresh.effort(1) == pytest.approx(0.5), 10, "summed effort")
    ros.call("clear_joint_forces", gz.JointRequest, joint_name="joint2")
    wait_until(lambda: fresh.effort(1) == 1.0, 10, "effort after clear")
    bad = ros.call("apply_joint_effort", gz.ApplyJointEffort, joint_name="nope", effort=1.0,
                   start_time=rospy.Time(0), duration=rospy.Duration(1))
    assert bad.success is False and "joint [nope] not found" in bad.status_message
    # a scoped name reaches the joint (Model::GetJoint); clear_joint_forces wants the bare one
    ros.call("apply_joint_effort", gz.ApplyJointEffort, joint_name="rrbot::joint2", effort=-0.5,
             start_time=rospy.Time(0), duration=rospy.Duration(-1))
    wait_until(lambda: fresh.effort(1) == pytest.approx(0.5), 10, "scoped effort")
    ros.call("clear_joint_forces", gz.JointRequest, joint_name="rrbot::joint2")
    fresh.wait_sim_time(0.1)
    assert fresh.effort(1) == pytest.approx(0.5)  # still applied
    ros.call("clear_joint_forces", gz.JointRequest, joint_name="joint2")
    wait_until(lambda: fresh.effort(1) == 1.0, 10, "effort after clear")
    bad = ros.call("apply_joint_effort", gz.ApplyJointEffort, joint_name="joint1",
                   effort=math.inf, start_time=rospy.Time(0), duration=rospy.Duration(1))
    assert bad.success is False and "finite" in bad.status_message


def test_reset_simulation_and_reset_world(ros, fresh):  # noqa: F811
    late = fresh.wait_sim_time(1.0)
    assert late[0] >= 1.0
    ros.call("reset_world")  # pose back to upright at rest, time runs on
    t, q, dq, *_ = fresh.latest()
    assert t >= late[0]
    assert max(abs(v) for v in q) < 1e-2 and max(abs(v) for v in dq) < 0.2
    ros.call("pause_physics")
    ros.call("reset_simulation")  # time back to 0
    ros.call("unpause_physics")
    fresh.clear()
    assert fresh.latest()[0] < 0.5


# ----- bad input on the wire ----------------------------------------------------------------
def test_non_finite_efforts_are_rejected_with_one_warning_per_burst(ros, fresh):  # noqa: F811
    pub = ros.publisher(1)
    pub.publish(1.25)
    wait_until(lambda: fresh.effort(0) == 1.25, 10, "effort 1.25")
    n0 = ros.sim.stderr().count("rejected effort")
    for v in (math.nan, math.inf, -math.inf, math.nan):
        pub.publish(v)
    fresh.wait_sim_time(0.3)
    assert fresh.effort(0) == 1.25  # the last valid command is kept
    wait_until(lambda: ros.sim.stderr().count("rejected effort") == n0 + 1, 5, "one warning")
    pub.publish(0.75)  # a valid command ends the burst
    wait_until(lambda: fresh.effort(0) == 0.75, 10, "effort 0.75")
    pub.publish(math.nan)
    wait_until(lambda: ros.sim.stderr().count("rejected effort") == n0 + 2, 5, "second burst")
    time.sleep(0.2)
    assert ros.sim.stderr().count("rejected effort") == n0 + 2
    assert fresh.effort(0) == 0.75
    line = next(ln for ln in ros.sim.stderr().splitlines() if "rejected effort" in ln)
    assert "nan" in line and "finite" in line and "1.25 N·m" in line


PUBLISH_AND_HANG = """
import time, rospy
from std_msgs.msg import Float64
rospy.init_node("dying_client", anonymous=True)
pub = rospy.Publisher("/rrbot/joint1_effort_controller/command", Float64, queue_size=1)
while pub.get_num_connections() < 1:
    time.sleep(0.01)
pub.publish(3.0)
print("sent", flush=True)
time.sleep(600)
"""


def test_a_dead_client_leaves_its_last_command_applied(ros, fresh, tmp_path):  # noqa: F811
    script = tmp_path / "dying_client.py"
    script.write_text(PUBLISH_AND_HANG)
    client = ros.system_python(script, name="dying")
    wait_until(lambda: fresh.effort(0) == 3.0, 20, "the client's command")
    client.kill()
    fresh.wait_sim_time(2.0)
    assert fresh.effort(0) == 3.0  # as in Gazebo: held after the client died
