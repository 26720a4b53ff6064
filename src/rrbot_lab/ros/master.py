"""Finding or starting the ROS master, loopback only.

``rrbot ros`` uses the master that answers at ``ROS_MASTER_URI`` (default
``http://127.0.0.1:11311``) and, when none answers, starts one inside its own
process (rosmaster's own ``ROSMasterHandler``, exactly what ``roscore``
runs), bound to 127.0.0.1. That master lives as long as the node, as with
``roslaunch`` starting a roscore for Gazebo.
"""

from __future__ import annotations

import contextlib
import os
import socket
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
    "loopback_env",
    "master_online",
    "master_uri",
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


def master_online(uri: str, *, timeout: float = 1.0) -> bool:
    """True when a ROS master answers ``getPid`` at ``uri`` within ``timeout`` s."""

    class _Transport(xmlrpc.client.Transport):
        def make_connection(self, host):
            conn = super().make_connection(host)
            conn.timeout = timeout
            return conn

    try:
        code, _, _ = xmlrpc.client.ServerProxy(uri, transport=_Transport()).getPid("/rrbot_probe")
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

    def stop(self) -> None:
        """Shut the master's XML-RPC server down."""
        node, self._node = self._node, None
        if node is not None:
            node.shutdown("rrbot ros exiting")


def _parse(uri: str) -> tuple[str, int]:
    p = urlparse(uri)
    if p.scheme != "http" or not p.hostname:
        raise MasterError(f"ROS_MASTER_URI={uri!r} is not an http URI; "
                          f"use e.g. {DEFAULT_MASTER_URI}")
    return p.hostname, p.port or 11311


def ensure_master(uri: str | None = None, *, timeout: float = 5.0) -> OwnMaster | None:
    """Use the master answering at ``uri``, or start one in this process on 127.0.0.1.

    Parameters
    ----------
    uri : str, optional
        Master URI (default :func:`master_uri`).
    timeout : float
        Seconds to wait for a started master to answer.

    Returns
    -------
    OwnMaster or None
        The master started here, or None when one was already running.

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
    return own
