"""The Gazebo world over ROS (ros/world.py): link/model states and the world services.

Real master, real ``rrbot ros`` (RTF 5), this test process and the system
``/usr/bin/python3`` tools as clients. Expected values come from the URDF,
computed here independently of MuJoCo: link frames by chaining the URDF's
joint origins and axis rotations with numpy, link-frame velocities in closed
form from the joint rates, joint torques of a wrench from the statics τ = Jᵀ F
(Jacobian of the force's point of application, the link's centre of mass),
and Gazebo's names and messages from gazebo_ros_api_plugin.cpp.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import time

import numpy as np
import pytest

from ros_support import SYSTEM_PYTHON, require_ros, ros, wait_until  # noqa: F401  (ros: fixture)
from urdf_fk import GRAVITY, Y, com, fk

pytestmark = [pytest.mark.ros, pytest.mark.filterwarnings("ignore::DeprecationWarning:rospy")]

LINKS = ["ground_plane::link", "rrbot::link1", "rrbot::link2", "rrbot::link3"]


@pytest.fixture(scope="module", autouse=True)
def _ros():
    require_ros()


@pytest.fixture(scope="module")
def sim(ros):  # noqa: F811
    proc = ros.start_sim("--rtf", "5", "--no-camera", "--no-laser", "--no-tf")
    yield proc
    ros.stop_sim()


@pytest.fixture(scope="module")
def gzmsg(ros):  # noqa: F811
    from rrbot_lab.ros import msgs

    return msgs.import_gazebo_msgs()[0]


def quat_y(a: float) -> np.ndarray:
    """(x, y, z, w) of a rotation by a about +y."""
    return np.array([0.0, math.sin(a / 2), 0.0, math.cos(a / 2)])


def same_rotation(q: np.ndarray, want: np.ndarray, tol: float) -> bool:
    return min(np.abs(q - want).max(), np.abs(q + want).max()) <= tol


def _pose(msg):
    p, o = msg.position, msg.orientation
    return np.array([p.x, p.y, p.z]), np.array([o.x, o.y, o.z, o.w])


def _vec(v):
    return np.array([v.x, v.y, v.z])


def _call(ros, name, typ, **kw):  # noqa: F811
    return ros.call(name, typ, **kw)


def _frozen_state(ros, q1, q2, run_s=0.3):  # noqa: F811
    """Set (q1, q2), let the arm fall for run_s of sim time, pause; (q, q̇) from Gazebo's own
    get_joint_properties."""
    gz = ros.gz
    ros.call("pause_physics")
    assert ros.set_configuration(q1, q2).success
    if run_s:
        t0 = _call(ros, "get_world_properties", gz.GetWorldProperties).sim_time
        ros.call("unpause_physics")
        wait_until(lambda: _call(ros, "get_world_properties", gz.GetWorldProperties).sim_time
                   >= t0 + run_s, 20, "the arm to move")
        ros.call("pause_physics")
    props = [_call(ros, "get_joint_properties", gz.GetJointProperties, joint_name=j)
             for j in ("joint1", "joint2")]
    q = np.array([p.position[0] for p in props])
    dq = np.array([p.rate[0] for p in props])
    return q, dq


# ----- topics -------------------------------------------------------------------------------
def test_topic_and_service_types(ros, sim):  # noqa: F811
    import rosgraph
    import rosservice

    types = dict(rosgraph.Master("/rrbot_test").getTopicTypes())
    assert types["/gazebo/link_states"] == "gazebo_msgs/LinkStates"
    assert types["/gazebo/model_states"] == "gazebo_msgs/ModelStates"
    want = {"get_model_state": "GetModelState", "set_model_state": "SetModelState",
            "get_link_state": "GetLinkState", "set_link_state": "SetLinkState",
            "get_model_properties": "GetModelProperties",
            "get_world_properties": "GetWorldProperties",
            "get_physics_properties": "GetPhysicsProperties",
            "set_physics_properties": "SetPhysicsProperties",
            "apply_body_wrench": "ApplyBodyWrench", "clear_body_wrenches": "BodyRequest"}
    for name, typ in want.items():
        assert rosservice.get_service_type(f"/gazebo/{name}") == f"gazebo_msgs/{typ}"


def test_link_states_against_urdf_kinematics(ros, sim, gzmsg):  # noqa: F811
    rospy = ros.rospy
    ros.call("pause_physics")
    assert ros.set_configuration(0.6, -1.1).success
    ros.call("unpause_physics")
    got = []
    sub = rospy.Subscriber("/gazebo/link_states", gzmsg.LinkStates, got.append, queue_size=2000)
    try:
        wait_until(lambda: len(got) >= 300, 20, "300 link_states messages")
    finally:
        sub.unregister()
    worst_p = worst_q = worst_v = 0.0
    for m in got[-200:]:
        assert list(m.name) == LINKS
        poses = [_pose(p) for p in m.pose]
        for k in (0, 1):  # the ground and the pole: fixed at the origin, at rest
            assert np.abs(poses[k][0]).max() == 0 and list(poses[k][1]) == [0, 0, 0, 1]
            assert np.abs(_vec(m.twist[k].linear)).max() == 0
        # the joint angles this message shows, from each moving link's rotation about y
        w2, w3 = (_vec(m.twist[k].angular) for k in (2, 3))
        q1 = 2 * math.atan2(poses[2][1][1], poses[2][1][3])
        q2 = 2 * math.atan2(poses[3][1][1], poses[3][1][3]) - q1
        want = fk(q1, q2)
        for k, link in ((2, "link2"), (3, "link3")):
            worst_p = max(worst_p, np.abs(poses[k][0] - want[link][0]).max())
        worst_q = max(worst_q, abs(poses[2][1][0]) + abs(poses[2][1][2]),
                      abs(poses[3][1][0]) + abs(poses[3][1][2]))  # only rotations about y
        # closed form: link2's origin is on joint 1's axis; link3's moves with ω1 × r
        v3 = np.cross(w2, want["link3"][0] - want["link2"][0])
        worst_v = max(worst_v, np.abs(_vec(m.twist[2].linear)).max(),
                      np.abs(_vec(m.twist[3].linear) - v3).max(),
                      abs(w2[0]) + abs(w2[2]) + abs(w3[0]) + abs(w3[2]))
    assert worst_p <= 1e-12 and worst_q <= 1e-12 and worst_v <= 1e-12
    assert max(abs(_vec(m.twist[3].linear)).max() for m in got) > 0.1  # it really moved


def test_link_state_service_against_joint_state(ros, sim):  # noqa: F811
    gz = ros.gz
    try:
        q, dq = _frozen_state(ros, 0.4, 0.9)
        assert np.abs(dq).min() > 0.05  # moving when paused
        want = fk(*q)
        for link in ("link1", "link2", "link3"):
            for name in (f"rrbot::{link}", link):  # scoped, or bare (World::EntityByName)
                res = _call(ros, "get_link_state", gz.GetLinkState, link_name=name,
                            reference_frame="world")
                assert res.success and res.status_message == "GetLinkState: got state"
                p, o = _pose(res.link_state.pose)
                assert np.abs(p - want[link][0]).max() <= 1e-12
                angle = {"link1": 0.0, "link2": q[0], "link3": q[0] + q[1]}[link]
                assert same_rotation(o, quat_y(angle), 1e-12)
                w = {"link1": 0.0, "link2": dq[0], "link3": dq[0] + dq[1]}[link]
                assert _vec(res.link_state.twist.angular) == pytest.approx([0, w, 0], abs=1e-12)
        v3 = np.cross(dq[0] * Y, want["link3"][0] - want["link2"][0])
        res = _call(ros, "get_link_state", gz.GetLinkState, link_name="rrbot::link3",
                    reference_frame="")
        assert _vec(res.link_state.twist.linear) == pytest.approx(v3, abs=1e-12)
        # relative to link2: joint 2's URDF origin and its rotation, whatever q1 is
        rel = _call(ros, "get_link_state", gz.GetLinkState, link_name="rrbot::link3",
                    reference_frame="rrbot::link2")
        p, o = _pose(rel.link_state.pose)
        assert p == pytest.approx([0, 0.1, 0.9], abs=1e-12)
        assert same_rotation(o, quat_y(q[1]), 1e-12)
        assert rel.link_state.reference_frame == "rrbot::link2"
        # Gazebo's failures, word for word
        for name, frame, says in (
                ("rrbot::link9", "", "GetLinkState: link not found, did you forget to scope "
                                     "the link by model name?"),
                ("rrbot::joint1", "", "GetLinkState: link not found"),
                ("rrbot::link3", "link9", "GetLinkState: reference reference_frame not found")):
            bad = _call(ros, "get_link_state", gz.GetLinkState, link_name=name,
                        reference_frame=frame)
            assert not bad.success and bad.status_message.startswith(says)
    finally:
        ros.call("unpause_physics")


def test_model_states_and_model_state_round_trip(ros, sim, gzmsg):  # noqa: F811
    gz = ros.gz
    rospy = ros.rospy
    m = rospy.wait_for_message("/gazebo/model_states", gzmsg.ModelStates, timeout=10)
    assert list(m.name) == ["ground_plane", "rrbot"]
    for pose, tw in zip(m.pose, m.twist, strict=True):
        p, o = _pose(pose)
        assert list(p) == [0, 0, 0] and list(o) == [0, 0, 0, 1]
        assert list(_vec(tw.linear)) + list(_vec(tw.angular)) == [0] * 6
    yaw = math.radians(30)
    pose = gz.SetModelStateRequest().model_state.pose
    pose.position.x, pose.position.y, pose.position.z = 1.0, -2.0, 0.5
    pose.orientation.z, pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    try:
        # the static ground plane moves and stays where it was put
        st = gzmsg.ModelState(model_name="ground_plane", pose=pose, reference_frame="world")
        res = _call(ros, "set_model_state", gz.SetModelState, model_state=st)
        assert res.success and res.status_message == "SetModelState: set model state done"
        got = _call(ros, "get_model_state", gz.GetModelState, model_name="ground_plane",
                    relative_entity_name="")
        p, o = _pose(got.pose)
        assert p == pytest.approx([1, -2, 0.5], abs=1e-15)
        assert o == pytest.approx([0, 0, math.sin(yaw / 2), math.cos(yaw / 2)], abs=1e-15)
        assert got.success and got.status_message == "GetModelState: got properties"
        link = _call(ros, "get_link_state", gz.GetLinkState, link_name="ground_plane::link")
        assert _pose(link.link_state.pose)[0] == pytest.approx([1, -2, 0.5], abs=1e-15)
        # rrbot as seen from the moved ground: the inverse transform
        rel = _call(ros, "get_model_state", gz.GetModelState, model_name="rrbot",
                    relative_entity_name="ground_plane")
        p, o = _pose(rel.pose)
        c, s = math.cos(yaw), math.sin(yaw)
        assert p == pytest.approx([-(c * 1 + s * -2), -(-s * 1 + c * -2), -0.5], abs=1e-12)
        assert same_rotation(o, np.array([0, 0, -math.sin(yaw / 2), math.cos(yaw / 2)]), 1e-12)
        assert rel.header.frame_id == "ground_plane"
        # rrbot is fixed to the world by its URDF joint: success, and it stays at the origin
        st = gzmsg.ModelState(model_name="rrbot", pose=pose, reference_frame="")
        res = _call(ros, "set_model_state", gz.SetModelState, model_state=st)
        assert res.success
        got = _call(ros, "get_model_state", gz.GetModelState, model_name="rrbot")
        assert list(_pose(got.pose)[0]) == [0, 0, 0]
        wait_until(lambda: "fixed to the world" in ros.sim.stderr(), 10, "the warning")
        for req, says in ((dict(model_name="robot"), "GetModelState: model does not exist"),
                          (dict(model_name="rrbot", relative_entity_name="nowhere"),
                           "GetModelState: reference relative_entity_name not found")):
            bad = _call(ros, "get_model_state", gz.GetModelState, **req)
            assert not bad.success and bad.status_message.startswith(says)
    finally:
        ros.call("reset_simulation")  # the ground back at the origin


def test_model_and_world_properties(ros, sim):  # noqa: F811
    gz = ros.gz
    p = _call(ros, "get_model_properties", gz.GetModelProperties, model_name="rrbot")
    assert p.success and list(p.body_names) == ["link1", "link2", "link3"]
    assert list(p.joint_names) == ["fixed", "joint1", "joint2"] and not p.is_static
    g = _call(ros, "get_model_properties", gz.GetModelProperties, model_name="ground_plane")
    assert list(g.body_names) == ["link"] and g.is_static
    w = _call(ros, "get_world_properties", gz.GetWorldProperties)
    assert list(w.model_names) == ["ground_plane", "rrbot"] and w.success and w.sim_time > 0


def test_physics_properties(ros, sim):  # noqa: F811
    gz = ros.gz
    props = _call(ros, "get_physics_properties", gz.GetPhysicsProperties)
    assert props.time_step == 0.001 and props.max_update_rate == pytest.approx(5000)  # RTF 5
    assert [props.gravity.x, props.gravity.y, props.gravity.z] == [0, 0, -9.81]
    req = dict(time_step=0.001, max_update_rate=5000.0, ode_config=props.ode_config)
    try:
        # no gravity: an arm at rest stays exactly where it is (hanging or not)
        q0, _ = _frozen_state(ros, 0.5, 0.7, run_s=0)
        ok = _call(ros, "set_physics_properties", gz.SetPhysicsProperties,
                   gravity=gz.SetPhysicsPropertiesRequest().gravity, **req)
        assert ok.success
        t0 = _call(ros, "get_world_properties", gz.GetWorldProperties).sim_time
        ros.call("unpause_physics")
        wait_until(lambda: _call(ros, "get_world_properties", gz.GetWorldProperties).sim_time
                   > t0 + 0.5, 20, "0.5 s without gravity")
        props2 = [_call(ros, "get_joint_properties", gz.GetJointProperties, joint_name=j)
                  for j in ("joint1", "joint2")]
        assert [p.position[0] for p in props2] == pytest.approx(list(q0), abs=1e-12)
        # max_update_rate is steps per wall second: 2000 → RTF 2
        req["max_update_rate"] = 2000.0
        assert _call(ros, "set_physics_properties", gz.SetPhysicsProperties,
                     gravity=props.gravity, **req).success
        assert _call(ros, "get_physics_properties",
                     gz.GetPhysicsProperties).max_update_rate == pytest.approx(2000)
        # a finer step: the same sim time, joint_states still every 20 ms of it
        ros.call("pause_physics")
        fine = _call(ros, "set_physics_properties", gz.SetPhysicsProperties,
                     gravity=props.gravity, **dict(req, time_step=0.0005))
        assert fine.success, fine.status_message
        now = _call(ros, "get_physics_properties", gz.GetPhysicsProperties)
        assert now.time_step == 0.0005 and now.max_update_rate == pytest.approx(2000)
        from sensor_msgs.msg import JointState

        stamps = []
        sub = ros.rospy.Subscriber("/rrbot/joint_states", JointState,
                                   lambda m: stamps.append(m.header.stamp.to_sec()))
        try:
            wait_until(lambda: sub.get_num_connections() >= 1, 10, "joint_states")
            ros.call("unpause_physics")
            wait_until(lambda: len(stamps) >= 20, 20, "joint_states at the new step")
        finally:
            sub.unregister()
            ros.call("pause_physics")
        assert np.diff(stamps[1:]) == pytest.approx(0.02, abs=1e-8)  # stamps in whole ns
        # 3 ms: 50 Hz joint_states would not be a whole number of steps
        bad = _call(ros, "set_physics_properties", gz.SetPhysicsProperties,
                    gravity=props.gravity, **dict(req, time_step=0.003))
        assert not bad.success and "not a whole number of 0.003 s" in bad.status_message
        assert _call(ros, "get_physics_properties", gz.GetPhysicsProperties).time_step == 0.0005
    finally:
        ros.call("pause_physics")
        ros.call("reset_simulation")  # t = 0: a whole number of any step
        req["max_update_rate"] = 5000.0
        back = _call(ros, "set_physics_properties", gz.SetPhysicsProperties,
                     gravity=props.gravity, **req)
        ros.call("unpause_physics")
        assert back.success, back.status_message


def test_apply_body_wrench_gives_the_statics_joint_torques(ros, sim):  # noqa: F811
    """A force F on link3 (at its centre of mass, world-aligned, as Gazebo applies it) and a
    torque T on link2 give the joints τ = Jᵀ [F; T]; efforts −τ (and −g(q), the few µN·m
    the 1e-5 kg camera's offset gives when hanging) hold the arm still at q = (π, 0)."""
    gz = ros.gz
    rospy = ros.rospy
    q = (math.pi, 0.0)
    frames = fk(*q)
    F = np.array([3.0, 0.0, -2.0])  # N, world
    T = np.array([0.0, 1.5, 0.0])  # N·m, world
    (m2, c2), (m3, c3) = com("link2"), com("link3")
    c2 = frames["link2"][0] + frames["link2"][1] @ c2
    c3 = frames["link3"][0] + frames["link3"][1] @ c3
    p1, p2 = frames["link2"][0], frames["link3"][0]  # the joints' axes pass through these
    tau = np.array([Y @ np.cross(c3 - p1, F) + T[1], Y @ np.cross(c3 - p2, F)])
    assert abs(tau[0]) > 1 and abs(tau[1]) > 1  # a real load on both joints
    tau_g = np.array([Y @ (np.cross(c2 - p1, m2 * GRAVITY) + np.cross(c3 - p1, m3 * GRAVITY)),
                      Y @ np.cross(c3 - p2, m3 * GRAVITY)])
    assert np.abs(tau_g).max() < 1e-5
    ros.call("pause_physics")
    try:
        assert ros.set_configuration(*q).success
        for body, f, t in (("rrbot::link3", F, np.zeros(3)), ("link2", np.zeros(3), T)):
            w = gz.ApplyBodyWrenchRequest().wrench
            w.force.x, w.force.y, w.force.z = f
            w.torque.x, w.torque.y, w.torque.z = t
            res = _call(ros, "apply_body_wrench", gz.ApplyBodyWrench, body_name=body,
                        reference_frame="world", wrench=w, start_time=rospy.Time(0),
                        duration=rospy.Duration(-1))
            assert res.success, res.status_message
        for j, e in (("joint1", -tau[0] - tau_g[0]), ("joint2", -tau[1] - tau_g[1])):
            assert _call(ros, "apply_joint_effort", gz.ApplyJointEffort, joint_name=j, effort=e,
                         start_time=rospy.Time(0), duration=rospy.Duration(-1)).success
        t0 = _call(ros, "get_world_properties", gz.GetWorldProperties).sim_time

        def state():
            ps = [_call(ros, "get_joint_properties", gz.GetJointProperties, joint_name=j)
                  for j in ("joint1", "joint2")]
            return np.array([p.position[0] for p in ps]), np.array([p.rate[0] for p in ps])

        def run(dt):
            t = _call(ros, "get_world_properties", gz.GetWorldProperties).sim_time
            ros.call("unpause_physics")
            wait_until(lambda: _call(ros, "get_world_properties", gz.GetWorldProperties)
                       .sim_time >= t + dt, 20, f"{dt} s of sim time")
            ros.call("pause_physics")

        run(1.0)
        qa, dqa = state()
        assert qa == pytest.approx(q, abs=1e-8) and np.abs(dqa).max() <= 1e-7, (qa, dqa)
        # a bare name is not a scoped name: clear_body_wrenches leaves it (GetScopedName())
        ros.call("clear_body_wrenches", gz.BodyRequest, body_name="link3")
        run(0.3)
        assert state()[0] == pytest.approx(q, abs=1e-6)
        ros.call("clear_body_wrenches", gz.BodyRequest, body_name="rrbot::link3")
        run(0.3)
        moved = state()[0] - np.array(q)
        assert np.abs(moved).max() > 1e-2  # only the joint efforts and link2's torque left
        bad = _call(ros, "apply_body_wrench", gz.ApplyBodyWrench, body_name="rrbot::link7",
                    reference_frame="", wrench=gz.ApplyBodyWrenchRequest().wrench,
                    start_time=rospy.Time(0), duration=rospy.Duration(1))
        assert not bad.success and bad.status_message == "ApplyBodyWrench: body does not exist"
        assert t0 > 0
    finally:
        for j in ("joint1", "joint2"):
            ros.call("clear_joint_forces", gz.JointRequest, joint_name=j)
        ros.call("clear_body_wrenches", gz.BodyRequest, body_name="rrbot::link2")
        ros.call("reset_simulation")
        ros.call("unpause_physics")


# ----- plain ROS tools ----------------------------------------------------------------------
def _tool_env(ros):  # noqa: F811
    from rrbot_lab.ros import msgs

    env = dict(ros.env)
    env["ROS_PACKAGE_PATH"] = str(msgs.packages_root())
    return env


def test_rosmsg_and_rossrv_show_every_generated_type(ros):  # noqa: F811
    from rrbot_lab.ros import msgs

    env = _tool_env(ros)
    # the CLI tools, once each
    out = subprocess.run(["rosmsg", "show", "gazebo_msgs/LinkStates"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[0] == "string[] name"
    assert "geometry_msgs/Pose[] pose" in out.stdout and "float64 w" in out.stdout
    out = subprocess.run(["rossrv", "show", "controller_manager_msgs/SwitchController"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "int32 STRICT=2" in out.stdout and "bool ok" in out.stdout
    # every type, through the same code the tools run (rosmsg's own functions, system python)
    names = list(msgs.definition_md5sums())
    script = ("import sys, rosmsg, rospkg\n"
              "rp = rospkg.RosPack()\n"
              "for full in sys.argv[1:]:\n"
              "    pkg, n = full.split('/')\n"
              "    kind = 'srv' if rosmsg.list_srvs(pkg, rospack=rp).count(full) else 'msg'\n"
              "    text = rosmsg.get_srv_text(full, rospack=rp) if kind == 'srv' else "
              "rosmsg.get_msg_text(full, rospack=rp)\n"
              "    print(full, kind, len(text.strip().splitlines()))\n")
    out = subprocess.run([SYSTEM_PYTHON, "-c", script, *names], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    shown = {ln.split()[0]: ln.split()[1:] for ln in out.stdout.splitlines()}
    assert set(shown) == set(names)
    for full, (kind, nlines) in shown.items():
        pkg, n = full.split("/")
        assert (msgs.definition_dir(pkg) / kind / f"{n}.{kind}").is_file(), full
        assert int(nlines) > 0


def test_rostopic_echo_and_rosbag_round_trip(ros, sim, tmp_path, gzmsg):  # noqa: F811
    import rosbag

    env = _tool_env(ros)
    for topic in ("/gazebo/link_states", "/gazebo/model_states"):
        out = subprocess.run(["rostopic", "echo", "-n", "1", topic], env=env,
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        assert "  - rrbot::link2\n" in out.stdout or "  - rrbot\n" in out.stdout, out.stdout
        assert "orientation:" in out.stdout and "angular:" in out.stdout
    bag = tmp_path / "world.bag"
    rec = ros.spawn([shutil.which("rosbag"), "record", "-O", str(bag), "-a", "--duration=2"],
                    name="rosbag-record")
    assert rec.wait(timeout=60) == 0, rec.stderr()
    with rosbag.Bag(str(bag)) as b:
        info = b.get_type_and_topic_info().topics
        assert info["/gazebo/link_states"].msg_type == "gazebo_msgs/LinkStates"
        assert info["/gazebo/model_states"].msg_type == "gazebo_msgs/ModelStates"
        recorded = [m for _, m, _ in b.read_messages(["/gazebo/link_states"])]
    assert len(recorded) > 100 and all(list(m.name) == LINKS for m in recorded)
    # play it back on another topic; what arrives equals what was recorded
    got = []
    sub = ros.rospy.Subscriber("/replay/link_states", gzmsg.LinkStates, got.append,
                               queue_size=None)
    try:
        time.sleep(0.3)
        play = ros.spawn([shutil.which("rosbag"), "play", "-q", "--topics",
                          "/gazebo/link_states", "-d", "1", str(bag),
                          "/gazebo/link_states:=/replay/link_states"], name="rosbag-play")
        assert play.wait(timeout=60) == 0, play.stderr()
        wait_until(lambda: len(got) >= len(recorded) * 0.9, 10, "the replayed messages")
    finally:
        sub.unregister()
    sent = {tuple(p.position.x for p in m.pose) + tuple(p.position.z for p in m.pose)
            for m in recorded}
    assert all(tuple(p.position.x for p in m.pose) + tuple(p.position.z for p in m.pose) in sent
               for m in got)
    assert os.path.getsize(bag) > 0
