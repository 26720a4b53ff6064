"""`rrbot ros` options: --command-timeout, --record, --duration, its own master, bad options."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from ros_support import SYSTEM_PYTHON, require_ros, ros, wait_until  # noqa: F401  (ros: fixture)

pytestmark = [pytest.mark.ros, pytest.mark.filterwarnings("ignore::DeprecationWarning:rospy")]


@pytest.fixture(scope="module", autouse=True)
def _ros():
    require_ros()

DYING_CLIENT = """
import time, rospy
from std_msgs.msg import Float64
rospy.init_node("dying_client", anonymous=True)
pub = rospy.Publisher("/rrbot/joint2_effort_controller/command", Float64, queue_size=1)
while pub.get_num_connections() < 1:
    time.sleep(0.01)
pub.publish(-2.5)
time.sleep(600)
"""


def test_command_timeout_zeroes_a_dead_clients_command(ros, tmp_path):  # noqa: F811
    sim = ros.start_sim("--rtf", "5", "--command-timeout", "0.5")
    states = ros.states()
    try:
        script = tmp_path / "dying.py"
        script.write_text(DYING_CLIENT)
        client = ros.system_python(script, name="dying")
        wait_until(lambda: states.effort(1) == -2.5, 20, "the client's command")
        client.kill()
        wait_until(lambda: states.effort(1) == 0.0, 20, "the command zeroed")
        msgs = states.snapshot()
        t_seen = next(m[0] for m in msgs if m[3][1] == -2.5)  # first sample with the command
        t_zero = next(m[0] for m in msgs if m[0] > t_seen and m[3][1] == 0.0)
        # zeroed 0.5 s of sim time after the command arrived (within one 20 ms sample)
        assert 0.5 - 0.021 <= t_zero - t_seen <= 0.5 + 0.021, (t_seen, t_zero)
        wait_until(lambda: "--command-timeout" in sim.stderr(), 5, "the timeout warning")
        assert sim.stderr().count("no command for 0.5 s") == 1
    finally:
        states.close()
        ros.stop_sim()


def test_record_writes_a_bag_of_the_run(ros, tmp_path):  # noqa: F811
    import rosbag

    bag_path = tmp_path / "run.bag"
    sim = ros.start_sim("--rtf", "5", "--duration", "3", "--record", str(bag_path))
    pub = ros.publisher(1)
    pub.publish(0.5)
    assert sim.wait(timeout=30) == 0, sim.stderr()
    with rosbag.Bag(str(bag_path)) as bag:
        info = bag.get_type_and_topic_info().topics
        js = [(t.to_sec(), m) for _, m, t in bag.read_messages(["/rrbot/joint_states"])]
        cmds = [m.data for _, m, _ in
                bag.read_messages(["/rrbot/joint1_effort_controller/command"])]
        clocks = [m.clock.to_sec() for _, m, _ in bag.read_messages(["/clock"])]
    assert info["/rrbot/joint_states"].msg_type == "sensor_msgs/JointState"
    assert len(js) == 151  # t = 0, 0.02, …, 3.00 s
    stamps = np.array([m.header.stamp.to_sec() for _, m in js])
    assert np.diff(stamps) == pytest.approx(0.02, abs=1e-6)
    assert [t for t, _ in js] == pytest.approx(stamps.tolist())  # bag time is sim time
    assert cmds == [0.5]
    assert clocks[-1] == pytest.approx(3.0) and np.all(np.diff(clocks) >= 0)
    assert any(m.effort[0] == 0.5 for _, m in js)


def test_own_master_started_and_gone_with_the_node(tmp_path):
    from rrbot_lab.ros.master import free_port, master_online
    from rrbot_lab.ros.procs import PARENT_ENV, stop_process

    uri = f"http://127.0.0.1:{free_port()}"
    env = dict(os.environ, ROS_MASTER_URI=uri, ROS_HOME=str(tmp_path), ROS_IP="127.0.0.1")
    env[PARENT_ENV] = str(os.getpid())
    proc = subprocess.Popen([sys.executable, "-m", "rrbot_lab.ros.node", "--rtf", "10"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        wait_until(lambda: master_online(uri, timeout=0.2) or proc.poll() is not None, 30,
                   "the node's own master")
        assert master_online(uri), proc.stderr.read() if proc.poll() is not None else ""
        import xmlrpc.client

        wait_until(lambda: "/clock" in {
            t for t, _ in xmlrpc.client.ServerProxy(uri).getSystemState("/t")[2][0]}, 20,
            "the node's publishers")
    finally:
        stop_process(proc, grace=5.0)
    assert proc.returncode == 0
    assert "(own master)" in proc.stderr.read()
    assert not master_online(uri, timeout=0.5)


@pytest.mark.parametrize(("args", "says"), [
    (["--rtf", "0"], "--rtf must be a finite number > 0"),
    (["--rtf", "fast"], "--rtf must be a number"),
    (["--rate", "47"], "--rate 47 Hz is not a whole number"),
    (["--params", "course"], "--params course is a model parameter set"),
    (["--params", "/nonexistent.urdf"], "neither 'gazebo' nor an existing URDF file"),
    (["--record", "out.txt"], "must end in .bag"),
    (["--torque-limit", "a,b"], "torque limit must be 'T' or 'T1,T2'"),
    (["--controllers", "turbo"], "--controllers 'turbo': unknown controller 'turbo'"),
    (["--controllers", "joint1_position_controller,nope"], "unknown controller 'nope'"),
    (["--world-rate", "47"], "--world-rate 47 Hz is not a whole number"),
    (["--namespace", "2x"], "--namespace '2x' must be a ROS name"),
    (["--controllers", "joint1_position_controller,joint1_effort_controller"],
     "both command joint1 (ros_control's resource conflict)"),
])
def test_bad_options_are_one_line_errors(args, says, tmp_path):
    out = subprocess.run([sys.executable, "-m", "rrbot_lab.ros.node", *args],
                         capture_output=True, text=True, timeout=60, cwd=tmp_path,
                         env=dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:9"))
    assert out.returncode == 2
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert says in lines[-1], out.stderr
    assert "Traceback" not in out.stderr


def test_remote_master_uri_is_refused_in_one_line(tmp_path):
    out = subprocess.run([sys.executable, "-m", "rrbot_lab.ros.node"], capture_output=True,
                         text=True, timeout=60,
                         env=dict(os.environ, ROS_MASTER_URI="http://192.0.2.1:11311",
                                  ROS_HOME=str(tmp_path)))
    assert out.returncode == 2
    assert "starts one only on 127.0.0.1" in out.stderr and "Traceback" not in out.stderr


def test_print_env_lets_the_system_python_import_gazebo_msgs(tmp_path):
    env = dict(os.environ, RRBOT_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("ROS_IP", None)
    env.pop("ROS_MASTER_URI", None)
    printed = subprocess.run([sys.executable, "-m", "rrbot_lab.ros.node", "--print-env"],
                             capture_output=True, text=True, timeout=60, env=env)
    assert printed.returncode == 0, printed.stderr
    assert "export ROS_MASTER_URI=http://127.0.0.1:11311" in printed.stdout
    script = (f"eval \"$({sys.executable} -m rrbot_lab.ros.node --print-env)\" && "
              f"{SYSTEM_PYTHON} -c 'from gazebo_msgs.srv import SetModelConfiguration as S; "
              "from controller_manager_msgs.srv import SwitchController as W; "
              "import os; print(S._md5sum, W._md5sum, os.environ[\"ROS_IP\"])' && "
              "rosmsg show gazebo_msgs/ModelStates && "
              "rossrv show controller_manager_msgs/ListControllers")
    out = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=60,
                         env=env)
    assert out.returncode == 0, out.stderr
    first, *shown = out.stdout.splitlines()
    # md5sums of real catkin builds (test_ros_msgs.py names the sources)
    assert first.split() == ["10e3139d3b669c40afc057d38956fff7",
                             "b29a7abc673b2c54c14b54e50f8d06a5", "127.0.0.1"]
    assert shown[0] == "string[] name" and "geometry_msgs/Twist[] twist" in shown
    assert "---" in shown and "controller_manager_msgs/ControllerState[] controller" in shown


def test_a_second_simulator_under_a_namespace_runs_beside_the_first(ros):  # noqa: F811
    import rosgraph
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    first = ros.start_sim("--rtf", "5", "--no-camera", "--no-laser", "--no-tf")
    second = ros.spawn([sys.executable, "-m", "rrbot_lab.ros.node", "--rtf", "5",
                        "--namespace", "two"], name="sim-two")
    master = rosgraph.Master("/rrbot_test")
    try:
        wait_until(lambda: "/two/gazebo/reset_world" in {s[0] for s in master.getSystemState()[2]}
                   or not second.alive(), 30, "the second simulator")
        assert second.alive(), second.stderr()
        nodes = {n for kind in master.getSystemState() for _, ns_ in kind for n in ns_}
        assert {"/gazebo", "/two/gazebo"} <= nodes
        types = dict(master.getTopicTypes())
        for t in ("/two/clock", "/two/rrbot/joint_states", "/two/gazebo/link_states"):
            assert t in types, t
        rospy = ros.rospy
        # an effort on the second's topic moves the second's joint 2, not the first's
        pub = rospy.Publisher("/two/rrbot/joint2_effort_controller/command", Float64,
                              queue_size=1, latch=True)
        pub.publish(3.0)
        wait_until(lambda: rospy.wait_for_message("/two/rrbot/joint_states", JointState,
                                                  timeout=5).effort[1] == 3.0, 20,
                   "the second's effort")
        assert rospy.wait_for_message("/rrbot/joint_states", JointState,
                                      timeout=5).effort[1] == 0.0
        w = rospy.ServiceProxy("/two/gazebo/get_world_properties",
                               ros.gz.GetWorldProperties)()
        assert w.success and list(w.model_names) == ["ground_plane", "rrbot"]
        assert first.alive() and second.alive()
        pub.unregister()
    finally:
        second.stop()
        ros.stop_sim()


def test_help_says_how_the_master_is_chosen():
    out = subprocess.run([sys.executable, "-m", "rrbot_lab.ros.node", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    text = " ".join(out.stdout.split())
    assert "uses the master answering at $ROS_MASTER_URI (default http://127.0.0.1:11311)" in text
    assert "starts one in its own process" in text and "refuses to start" in text
    assert "unless --namespace NS puts it beside the first" in text
    assert "--controllers effort|position|velocity|NAMES" in text


def test_a_second_simulator_is_refused_and_the_first_lives_on(tmp_path):
    """Before: the second /gazebo made the master shut the first down, which stopped the
    master it had started, and both died with [Errno 111] Connection refused."""
    import xmlrpc.client

    from rrbot_lab.ros.master import free_port, master_online
    from rrbot_lab.ros.procs import PARENT_ENV, stop_process

    uri = f"http://127.0.0.1:{free_port()}"
    env = dict(os.environ, ROS_MASTER_URI=uri, ROS_HOME=str(tmp_path), ROS_IP="127.0.0.1")
    env[PARENT_ENV] = str(os.getpid())
    args = [sys.executable, "-m", "rrbot_lab.ros.node", "--rtf", "5", "--no-camera",
            "--no-laser", "--no-tf"]
    first = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)
    try:
        master = xmlrpc.client.ServerProxy(uri)
        wait_until(lambda: master_online(uri, timeout=0.2) and "/gazebo/reset_world" in {
            s for s, _ in master.getSystemState("/t")[2][2]}, 30, "the first simulator")
        second = subprocess.run(args, env=env, capture_output=True, text=True, timeout=60)
        assert second.returncode == 2
        lines = [ln for ln in second.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1, second.stderr
        assert "a simulator already runs on " + uri in lines[0]
        assert "node /gazebo at http://127.0.0.1:" in lines[0]
        assert f"(pid {first.pid})" in lines[0]
        time.sleep(0.5)
        assert first.poll() is None and master_online(uri)
        code, _, pid = xmlrpc.client.ServerProxy(master.lookupNode("/t", "/gazebo")[2]).getPid(
            "/t")
        assert (code, pid) == (1, first.pid)
    finally:
        stop_process(first, grace=5.0)
    assert first.returncode == 0, first.stderr.read()


def test_duration_exits_and_trajectory_is_written(ros, tmp_path):  # noqa: F811
    traj = tmp_path / "traj.npz"
    # paused until the command is connected: at RTF 10 the second of sim time is 0.1 s of
    # wall time, over before a publisher could connect
    sim = ros.start_sim("--rtf", "10", "--duration", "1", "--trajectory", str(traj), "--paused")
    ros.publisher(2).publish(1.0)
    ros.call("unpause_physics")
    t0 = time.monotonic()
    assert sim.wait(timeout=30) == 0
    assert time.monotonic() - t0 < 5
    data = np.load(traj)
    assert data["t"][-1] == pytest.approx(1.0) and len(data["t"]) == 51
    assert data["x"].shape == (51, 4) and data["u"].shape == (51, 2)
    assert math.isfinite(float(data["x"][-1, 0]))
