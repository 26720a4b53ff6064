"""One simulator per master: find the ``/gazebo`` node already serving one.

A ROS 1 master keeps one node per name: when a second node registers a name,
the master tells the first to shut down (rosmaster's ``registerPublisher``
/ ``registerService`` … → ``_shutdown_node`` "new node registered with same
name"). Two ``rrbot ros`` on one master are both ``/gazebo``, so the second
shut the first down; the first, which had started the master inside its own
process, then stopped that master on its way out, and the second lost it:
both died with ``[Errno 111] Connection refused``. ``rrbot ros`` therefore
asks the master for ``/gazebo`` before registering and refuses to start when
that node answers.
"""

from __future__ import annotations

import xmlrpc.client

from .master import xmlrpc_proxy

__all__ = ["running_simulator"]


def running_simulator(master_uri: str, node: str = "/gazebo", *,
                      timeout: float = 2.0) -> str | None:
    """Describe the live node ``node`` on the master at ``master_uri``, or None.

    Returns
    -------
    str or None
        ``"node /gazebo at http://127.0.0.1:41234/ (pid 1234)"`` when the master
        knows the node and it answers ``getPid`` (the pid part is left out if
        it does not say); None when no such node is registered or the
        registered one is gone (the master then lets a new one take the name).
    """

    try:
        code, _, uri = xmlrpc_proxy(master_uri, timeout=timeout).lookupNode("/rrbot_probe", node)
    except (OSError, xmlrpc.client.Error, ValueError):
        return None
    if code != 1 or not uri:
        return None
    try:
        code, _, pid = xmlrpc_proxy(uri, timeout=timeout).getPid("/rrbot_probe")
    except (OSError, xmlrpc.client.Error, ValueError):
        return None  # registered but dead: a stale entry
    return f"node {node} at {uri}" + (f" (pid {pid})" if code == 1 else "")
