"""Support for the ROS tests: skip-or-fail, a private master, processes that never outlive tests.

Import from test modules (this is not a conftest)::

    from ros_support import require_ros, ros  # noqa: F401  (``ros`` is a fixture)

* :func:`require_ros` skips with a one-line reason when ROS 1 is missing;
  with ``RRBOT_REQUIRE_ROS=1`` (CI sets it) the same situation fails instead.
* The session fixture ``ros`` starts a real rosmaster (``rosmaster --core``
  code, run with our die-with-parent guard) on a free 127.0.0.1 port, points
  this process at it (ROS_MASTER_URI, ROS_IP, a private ROS_HOME) and makes
  the pytest process a rospy node (``/rrbot_test``) so tests can subscribe
  and call services directly. Every process it starts gets its own process
  group, is stopped by a finalizer, and is SIGTERMed by the kernel if pytest
  itself dies (``PR_SET_PDEATHSIG``).
* One simulator at a time: :meth:`RosSession.start_sim` stops the previous one
  (two nodes named ``/gazebo`` on one master would replace each other).
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

REQUIRE_ENV = "RRBOT_REQUIRE_ROS"
SYSTEM_PYTHON = "/usr/bin/python3"
_VENV_MODULES = ("rospy", "rosgraph", "rosmaster", "rosbag", "genpy", "genmsg", "std_msgs.msg",
                 "sensor_msgs.msg", "std_srvs.srv", "rosgraph_msgs.msg")
#: a launcher for the system python: die with the parent, then run a script as __main__
_SHIM = ("import ctypes, os, runpy, sys\n"
         "ctypes.CDLL(None).prctl(1, 15)\n"
         "if str(os.getppid()) != os.environ.get('RRBOT_PARENT_PID'): os._exit(3)\n"
         "sys.argv = sys.argv[1:]\n"
         "runpy.run_path(sys.argv[0], run_name='__main__')\n")


def ros_missing_reason() -> str | None:
    """Why the ROS tests cannot run here (one line), or None when they can."""
    missing = []
    for mod in _VENV_MODULES:
        try:
            __import__(mod)
        except ImportError:
            missing.append(mod.split(".")[0])
    if missing:
        return (f"ROS 1 not importable in this Python ({', '.join(missing)}); run "
                "scripts/install-system-deps.sh (as root) and scripts/link-system-ros.sh")
    if not os.access(SYSTEM_PYTHON, os.X_OK):
        return f"{SYSTEM_PYTHON} (the students' Python) is missing"
    probe = subprocess.run([SYSTEM_PYTHON, "-c", "import rospy, sensor_msgs.msg, std_srvs.srv"],
                           capture_output=True, timeout=30)
    if probe.returncode != 0:
        return f"{SYSTEM_PYTHON} cannot import rospy (install python3-rospy from Debian)"
    if shutil.which("rostopic") is None:
        return "the rostopic tool is missing (install python3-rostopic from Debian)"
    return None


_REASON: list[str | None] = []


def require_ros() -> None:
    """Skip (or, under ``RRBOT_REQUIRE_ROS=1``, fail) when ROS 1 cannot run here."""
    if not _REASON:
        _REASON.append(ros_missing_reason())
    reason = _REASON[0]
    if reason is None:
        return
    if os.environ.get(REQUIRE_ENV) == "1":
        pytest.fail(f"{REQUIRE_ENV}=1 but {reason}", pytrace=False)
    pytest.skip(reason)


def _free_port() -> int:
    from rrbot_lab.ros.master import free_port

    return free_port()


class Proc:
    """A started process with its output in files, stopped by :meth:`stop`."""

    def __init__(self, args: list[str], *, env: dict[str, str], log_dir: Path, name: str,
                 cwd: str | None = None) -> None:
        self.name = name
        self.out_path = log_dir / f"{name}.out"
        self.err_path = log_dir / f"{name}.err"
        self._out = open(self.out_path, "w")  # noqa: SIM115 - closed in stop()
        self._err = open(self.err_path, "w")  # noqa: SIM115
        self.popen = subprocess.Popen(args, env=env, stdout=self._out, stderr=self._err,
                                      start_new_session=True, cwd=cwd)

    @property
    def pid(self) -> int:
        """Process id."""
        return self.popen.pid

    def alive(self) -> bool:
        """True while running."""
        return self.popen.poll() is None

    def wait(self, timeout: float) -> int:
        """Exit status, waiting up to ``timeout`` s (TimeoutExpired beyond)."""
        return self.popen.wait(timeout=timeout)

    def stderr(self) -> str:
        """Everything written to stderr so far."""
        self._err.flush()
        return self.err_path.read_text()

    def stdout(self) -> str:
        """Everything written to stdout so far."""
        self._out.flush()
        return self.out_path.read_text()

    def kill(self) -> None:
        """SIGKILL at once (a client that dies)."""
        from rrbot_lab.ros.procs import stop_process

        stop_process(self.popen, grace=0.0)

    def stop(self, grace: float = 3.0) -> None:
        """SIGINT, then SIGKILL after ``grace`` s; close the log files."""
        from rrbot_lab.ros.procs import stop_process

        stop_process(self.popen, grace=grace)
        self._out.close()
        self._err.close()


class RosSession:
    """A private master, this process as a rospy node, and the processes started on it."""

    def __init__(self, tmp: Path) -> None:
        from rrbot_lab.ros.procs import PARENT_ENV

        self.tmp = tmp
        self.port = _free_port()
        self.uri = f"http://127.0.0.1:{self.port}"
        self.procs: list[Proc] = []
        self.sim: Proc | None = None
        self._n = 0
        env = dict(os.environ)
        env.update({"ROS_MASTER_URI": self.uri, "ROS_IP": "127.0.0.1",
                    "ROS_HOME": str(tmp / "ros_home"), "RRBOT_CACHE_DIR": str(tmp / "cache"),
                    PARENT_ENV: str(os.getpid()), "PYTHONUNBUFFERED": "1",
                    "OPENBLAS_NUM_THREADS": "1"})
        env.pop("ROS_HOSTNAME", None)
        self.env = env
        try:
            self._start(env)
        except BaseException:
            for proc in reversed(self.procs):
                proc.stop(grace=1.0)
            raise

    def _start(self, env: dict[str, str]) -> None:
        from rrbot_lab.ros.master import master_online

        self.master = self.spawn(
            [sys.executable, "-c",
             "from rrbot_lab.ros.procs import die_with_parent; die_with_parent(); "
             f"import rosmaster; rosmaster.rosmaster_main(['rosmaster', '--core', '-p', "
             f"'{self.port}'])"], name="rosmaster")
        deadline = time.monotonic() + 20
        while not master_online(self.uri, timeout=0.5):
            if time.monotonic() > deadline or not self.master.alive():
                raise RuntimeError(f"rosmaster did not start: {self.master.stderr()[-500:]}")
            time.sleep(0.05)
        # gazebo_msgs generated once into the session cache, visible to every child
        from rrbot_lab.ros import msgs

        os.environ["RRBOT_CACHE_DIR"] = env["RRBOT_CACHE_DIR"]
        self.msg_path = str(msgs.ensure_generated())
        env["PYTHONPATH"] = os.pathsep.join(
            [self.msg_path, *[p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]])
        for key in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOME"):
            os.environ[key] = env[key]
        os.environ.pop("ROS_HOSTNAME", None)
        import rospy

        _, self.gz = msgs.import_gazebo_msgs()
        # the test process as a node, before any simulator sets /use_sim_time: wall time here
        rospy.init_node("rrbot_test", anonymous=True, disable_signals=True)
        self.rospy = rospy

    # ----- processes ----------------------------------------------------------------------
    def spawn(self, args: list[str], *, name: str | None = None) -> Proc:
        """Start ``args`` in its own process group (stopped at session end at the latest)."""
        self._n += 1
        proc = Proc(args, env=self.env, log_dir=self.tmp, name=f"{self._n:02d}-{name or 'p'}")
        self.procs.append(proc)
        return proc

    def system_python(self, script: str | Path, *args: str, name: str = "client") -> Proc:
        """Run ``script`` with the system ``/usr/bin/python3`` (like a student's script)."""
        return self.spawn([SYSTEM_PYTHON, "-c", _SHIM, str(script), *map(str, args)], name=name)

    def start_sim(self, *args: str, wait: bool = True, sensors: bool = False) -> Proc:
        """Start ``python -m rrbot_lab.ros.node ARGS`` (stopping any running simulator first).

        Without ``sensors`` the simulator starts no tf, camera or laser: tests of joint
        timing then do not share the two cores with robot_state_publisher.
        """
        self.stop_sim()
        extra = () if sensors else ("--no-tf", "--no-camera", "--no-laser")
        proc = self.spawn([sys.executable, "-m", "rrbot_lab.ros.node", *args, *extra],
                          name="sim")
        self.sim = proc
        if wait:
            self.wait_for_sim(proc)
        return proc

    def wait_for_sim(self, proc: Proc, timeout: float = 30.0) -> None:
        """Until the simulator serves its services (or fail with its stderr)."""
        import rosgraph

        master = rosgraph.Master("/rrbot_test")
        deadline = time.monotonic() + timeout
        while True:
            try:
                _, _, srvs = master.getSystemState()
                names = {s[0] for s in srvs}
                if {"/gazebo/reset_world", "/gazebo/unpause_physics"} <= names:
                    uri = master.lookupService("/gazebo/reset_world")
                    if uri and self._node_pid_ok(master, proc):
                        return
            except Exception:  # master busy or node half registered: retry
                pass
            if not proc.alive():
                pytest.fail(f"rrbot ros exited early: {proc.stderr()[-800:]}", pytrace=False)
            if time.monotonic() > deadline:
                pytest.fail(f"rrbot ros did not come up in {timeout} s: {proc.stderr()[-800:]}",
                            pytrace=False)
            time.sleep(0.05)

    @staticmethod
    def _node_pid_ok(master, proc: Proc) -> bool:
        """The /gazebo node registered is this process (not a previous one going away)."""
        import xmlrpc.client

        try:
            uri = master.lookupNode("/gazebo")
            code, _, pid = xmlrpc.client.ServerProxy(uri).getPid("/rrbot_test")
            return code == 1 and pid == proc.pid
        except Exception:
            return False

    def stop_sim(self) -> None:
        """Stop the running simulator, if any."""
        if self.sim is not None:
            self.sim.stop()
            self.sim = None

    def close(self) -> None:
        """Shut this node down and stop every process (reverse start order)."""
        try:
            self.rospy.signal_shutdown("tests done")
        except Exception:
            pass
        for proc in reversed(self.procs):
            proc.stop(grace=2.0)

    # ----- ROS helpers --------------------------------------------------------------------
    def call(self, name: str, srv_type=None, **req):
        """Call service ``/gazebo/NAME`` (std_srvs/Empty unless ``srv_type``)."""
        from std_srvs.srv import Empty

        rospy = self.rospy
        full = name if name.startswith("/") else f"/gazebo/{name}"
        rospy.wait_for_service(full, timeout=10)
        return rospy.ServiceProxy(full, srv_type or Empty)(**req)

    def publisher(self, joint: int):
        """A Float64 publisher on joint ``joint``'s effort topic, connected to the simulator."""
        from std_msgs.msg import Float64

        pub = self.rospy.Publisher(f"/rrbot/joint{joint}_effort_controller/command", Float64,
                                   queue_size=10, tcp_nodelay=True)
        wait_until(lambda: pub.get_num_connections() >= 1, 10, "effort topic connection")
        return pub

    def states(self) -> JointStates:
        """A subscriber collecting ``/rrbot/joint_states`` (unsubscribe with ``close()``)."""
        return JointStates(self.rospy)

    def set_configuration(self, q1: float, q2: float):
        """set_model_configuration(rrbot, [joint1, joint2], [q1, q2]) (rad); the response."""
        return self.call("set_model_configuration", self.gz.SetModelConfiguration,
                         model_name="rrbot", urdf_param_name="", joint_names=["joint1", "joint2"],
                         joint_positions=[q1, q2])


class JointStates:
    """Collects JointState messages: (stamp s, position, velocity, effort, wall s received)."""

    def __init__(self, rospy) -> None:
        from sensor_msgs.msg import JointState

        self._lock = threading.Lock()
        self.msgs: list[tuple] = []
        self.sub = rospy.Subscriber("/rrbot/joint_states", JointState, self._cb, queue_size=200,
                                    tcp_nodelay=True)
        wait_until(lambda: self.sub.get_num_connections() >= 1, 10, "joint_states connection")

    def _cb(self, m) -> None:
        with self._lock:
            self.msgs.append((m.header.stamp.to_sec(), list(m.position), list(m.velocity),
                              list(m.effort), time.perf_counter(), list(m.name)))

    def clear(self) -> None:
        """Forget what was received."""
        with self._lock:
            self.msgs.clear()

    def snapshot(self) -> list[tuple]:
        """A copy of what was received so far."""
        with self._lock:
            return list(self.msgs)

    def effort(self, i: int) -> float | None:
        """Effort of joint index i (0 or 1) in the newest message, N·m (None before any)."""
        with self._lock:
            return self.msgs[-1][3][i] if self.msgs else None

    def latest(self, timeout: float = 5.0) -> tuple:
        """The next message received from now on."""
        n = len(self.snapshot())
        wait_until(lambda: len(self.snapshot()) > n, timeout, "a joint_states message")
        return self.snapshot()[-1]

    def wait_sim_time(self, dt: float, timeout: float = 30.0) -> tuple:
        """Wait until ``dt`` s of sim time pass (by stamps); return the last message."""
        t0 = self.latest(timeout)[0]
        wait_until(lambda: self.snapshot()[-1][0] >= t0 + dt - 1e-9, timeout,
                   f"{dt} s of sim time")
        return self.snapshot()[-1]

    def close(self) -> None:
        """Unsubscribe."""
        self.sub.unregister()


def wait_until(cond: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``cond`` every 10 ms; fail the test after ``timeout`` s naming ``what``."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}", pytrace=False)
        time.sleep(0.01)


def deg(x: float) -> float:
    """Radians to degrees."""
    return math.degrees(x)


_SESSION: list[RosSession] = []


@pytest.fixture(scope="session")
def ros(request, tmp_path_factory) -> RosSession:
    """The session's private ROS graph (see the module docstring).

    One per pytest process even when several modules import this fixture
    (rospy allows one node per process): created on first use, closed when
    pytest ends.
    """
    require_ros()
    if not _SESSION:
        session = RosSession(tmp_path_factory.mktemp("ros"))
        _SESSION.append(session)
        request.config.add_cleanup(session.close)
    return _SESSION[0]
