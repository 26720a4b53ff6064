"""Finding or starting the ROS master, loopback only.

``rrbot ros`` uses the master that answers at ``ROS_MASTER_URI`` (default
``http://127.0.0.1:11311``) and, when none answers, starts one inside its own
process (rosmaster's own ``ROSMasterHandler``, exactly what ``roscore``
runs), bound to 127.0.0.1. That master lives as long as the node, as with
``roslaunch`` starting a roscore for Gazebo.

``roscore`` is the master *and* the ``rosout`` node (roslaunch's
``roscore.xml``), which subscribes to every node's ``/rosout`` and republishes
it on ``/rosout_agg`` (what ``rqt_console`` and ``rostopic echo /rosout_agg``
read, and what it writes to ``$ROS_HOME/log/rosout.log``). So with its own
master, :func:`ensure_master` also starts Debian's ``rosout`` executable
(package ``rosout``) as a child that dies with this process, unless a
``/rosout`` node is already registered.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
import uuid
import xmlrpc.client
from dataclasses import dataclass
from urllib.parse import urlparse

__all__ = [
    "DEFAULT_MASTER_URI",
    "MasterError",
    "OwnMaster",
    "ensure_master",
    "free_port",
    "xmlrpc_proxy",
    "loopback_env",
    "master_online",
    "master_uri",
    "start_rosout",
]

DEFAULT_MASTER_URI = "http://127.0.0.1:11311"
_LOOPBACK = ("127.0.0.1", "localhost", "::1")


class MasterError(RuntimeError):
    """No master answers and none can be started where ROS_MASTER_URI points."""


def master_uri(env: dict[str, str] | None = None) -> str:
    """``ROS_MASTER_URI`` from ``env`` (default ``os.environ``), or the loopback default."""
    env = os.environ if env is None else env
    return env.get("ROS_MASTER_URI") or DEFAULT_MASTER_URI


def loopback_env(env: dict[str, str] | None = None, *, uri: str | None = None) -> dict[str, str]:
    """A copy of ``env`` set up for loopback-only ROS.

    ``ROS_IP=127.0.0.1`` (unless ROS_IP or ROS_HOSTNAME is already set) makes
    rospy bind its XML-RPC and TCPROS servers to 127.0.0.1 only;
    ``ROS_MASTER_URI`` is ``uri`` or the existing value or the default.
    """
    out = dict(os.environ if env is None else env)
    if not out.get("ROS_IP") and not out.get("ROS_HOSTNAME"):
        out["ROS_IP"] = "127.0.0.1"
    out["ROS_MASTER_URI"] = uri or master_uri(out)
    return out


def xmlrpc_proxy(uri: str, *, timeout: float) -> xmlrpc.client.ServerProxy:
    """An XML-RPC proxy of a ROS master or node whose calls give up after ``timeout`` s."""

    class _Transport(xmlrpc.client.Transport):
        def make_connection(self, host):
            conn = super().make_connection(host)
            conn.timeout = timeout
            return conn

    return xmlrpc.client.ServerProxy(uri, transport=_Transport())


def master_online(uri: str, *, timeout: float = 1.0) -> bool:
    """True when a ROS master answers ``getPid`` at ``uri`` within ``timeout`` s."""
    try:
        code, _, _ = xmlrpc_proxy(uri, timeout=timeout).getPid("/rrbot_probe")
        return code == 1
    except (OSError, xmlrpc.client.Error, ValueError):
        return False


def free_port() -> int:
    """A TCP port on 127.0.0.1 free right now (the OS picks it)."""
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class OwnMaster:
    """A master running in this process (stop it with :meth:`stop`)."""

    uri: str
    _node: object
    rosout: subprocess.Popen | None = None  # the rosout node started with it

    def stop(self) -> None:
        """Stop rosout, then shut the master's XML-RPC server down."""
        from .procs import stop_process

        proc, self.rosout = self.rosout, None
        stop_process(proc, grace=2.0)
        node, self._node = self._node, None
        if node is not None:
            node.shutdown("rrbot ros exiting")


def start_rosout(uri: str) -> subprocess.Popen | None:
    """Start the ``rosout`` node on the master at ``uri`` (unless ``/rosout`` is registered).

    Returns
    -------
    subprocess.Popen or None
        The process, or None when one runs already or (after one line on
        stderr) when Debian's ``rosout`` package is not installed.
    """
    import rosgraph

    from .procs import ros_executable, spawn_with_parent

    try:
        rosgraph.Master("/rrbot_probe", master_uri=uri).lookupNode("/rosout")
        return None  # someone runs it (a roscore)
    except Exception:  # rosgraph.MasterError: not registered
        pass
    exe = ros_executable("rosout", "rosout")
    if exe is None:
        print("rrbot ros: note: no /rosout_agg: the rosout node is not installed (Debian "
              "package rosout; scripts/install-system-deps.sh)", file=sys.stderr, flush=True)
        return None
    env = loopback_env(uri=uri)
    try:  # rosout writes $ROS_LOG_DIR or $ROS_HOME/log/rosout.log (roslaunch makes the folder)
        import rospkg

        os.makedirs(rospkg.get_log_dir(env), exist_ok=True)
    except (ImportError, OSError):
        pass
    # roscore.xml: <node pkg="rosout" type="rosout" name="rosout" respawn="true"/>
    return spawn_with_parent([exe, "__name:=rosout"], env=env, stdout=subprocess.DEVNULL)


def _parse(uri: str) -> tuple[str, int]:
    p = urlparse(uri)
    if p.scheme != "http" or not p.hostname:
        raise MasterError(f"ROS_MASTER_URI={uri!r} is not an http URI; "
                          f"use e.g. {DEFAULT_MASTER_URI}")
    return p.hostname, p.port or 11311


def ensure_master(uri: str | None = None, *, timeout: float = 5.0,
                  rosout: bool = True) -> OwnMaster | None:
    """Use the master answering at ``uri``, or start one in this process on 127.0.0.1.

    Parameters
    ----------
    uri : str, optional
        Master URI (default :func:`master_uri`).
    timeout : float
        Seconds to wait for a started master to answer.
    rosout : bool
        With a master started here, also start the ``rosout`` node, as
        ``roscore`` does (default True).

    Returns
    -------
    OwnMaster or None
        The master started here (with its rosout), or None when one was
        already running.

    Raises
    ------
    MasterError
        If ``uri`` is not on this machine, or the port is taken by something
        that is not a ROS master.
    """
    uri = uri or master_uri()
    host, port = _parse(uri)
    if master_online(uri):
        return None
    if host not in _LOOPBACK:
        raise MasterError(f"no ROS master answers at {uri}, and rrbot ros starts one only on "
                          f"127.0.0.1; start roscore there or set ROS_MASTER_URI="
                          f"http://127.0.0.1:{port}")
    import rosgraph.xmlrpc
    import rosmaster.master_api

    # rosgraph binds to 127.0.0.1 only when ROS_IP/ROS_HOSTNAME says loopback
    if not os.environ.get("ROS_IP") and not os.environ.get("ROS_HOSTNAME"):
        os.environ["ROS_IP"] = "127.0.0.1"
    errors: list[BaseException] = []
    handler = rosmaster.master_api.ROSMasterHandler(rosmaster.master_api.NUM_WORKERS)
    node = rosgraph.xmlrpc.XmlRpcNode(port, handler, on_run_error=errors.append)
    with contextlib.redirect_stdout(None):  # rosgraph prints bind errors itself
        node.start()
        deadline = time.monotonic() + timeout
        while not node.uri and not errors and time.monotonic() < deadline:
            time.sleep(0.005)
    if errors or not node.uri:
        node.shutdown("failed to start")
        why = errors[0] if errors else "no answer"
        raise MasterError(f"cannot start a ROS master on 127.0.0.1:{port} ({why}); "
                          "pick a free port in ROS_MASTER_URI")
    own = OwnMaster(uri=f"http://127.0.0.1:{port}", _node=node)
    # what roscore sets, so tools that read these (rosbag, roswtf) behave
    handler.setParam("/rrbot", "/run_id", str(uuid.uuid1()))
    handler.setParam("/rrbot", "/rosversion", "1.15")
    handler.setParam("/rrbot", "/rosdistro", "debian")
    if not master_online(own.uri):
        own.stop()
        raise MasterError(f"a ROS master started on 127.0.0.1:{port} does not answer")
    if rosout:
        own.rosout = start_rosout(own.uri)
    return own
