"""Child processes that never outlive their parent (the ROS backend and tests start many)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

__all__ = ["PARENT_ENV", "die_with_parent", "ros_executable", "spawn_with_parent",
           "stop_process"]

#: a process started with this variable set to its parent's pid dies with that parent
PARENT_ENV = "RRBOT_PARENT_PID"
#: run argv[1:] (any executable) after arranging SIGTERM on the parent's death
_EXEC_SHIM = ("import ctypes, os, sys\n"
              "ctypes.CDLL(None).prctl(1, 15)\n"
              "if str(os.getppid()) != os.environ.get('RRBOT_PARENT_PID'): os._exit(3)\n"
              "os.execv(sys.argv[1], sys.argv[1:])\n")


def die_with_parent() -> None:
    """If ``$RRBOT_PARENT_PID`` is set, get SIGTERM when the parent dies (Linux prctl).

    Exits at once when the parent is already gone (it died before the prctl).
    """
    parent = os.environ.get(PARENT_ENV)
    if not parent:
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM))  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if str(os.getppid()) != parent:
        os._exit(3)


def stop_process(proc: subprocess.Popen | None, *, grace: float = 3.0) -> None:
    """SIGINT the process group (rospy shuts down cleanly), then SIGKILL it after ``grace`` s.

    The process must have been started with ``start_new_session=True`` (its
    own process group). Safe to call twice or on a process that has exited.
    """
    if proc is None:
        return
    if proc.poll() is None and grace > 0:
        try:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            pass
        except (ProcessLookupError, PermissionError):
            pass
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        proc.wait()
    else:
        # the leader exited; anything it left in its group goes too
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def ros_executable(package: str, name: str) -> str | None:
    """Path of a ROS node executable (Debian: ``/usr/lib/PACKAGE/NAME``), or None if missing.

    Found the way ``rosrun``/roslaunch find it (``roslib.packages.find_node``).
    """
    try:
        import roslib.packages

        found = roslib.packages.find_node(package, name)
    except Exception:  # roslib missing or the package unknown
        found = []
    return found[0] if found else None


def spawn_with_parent(args: list[str], *, env: dict[str, str] | None = None,
                      stdout=None, stderr=None) -> subprocess.Popen:
    """Start ``args`` (any executable, e.g. a roscpp node) so that it dies with this process.

    A tiny Python shim sets ``PR_SET_PDEATHSIG`` and then execs ``args``
    (the setting survives exec), in a new session so that :func:`stop_process`
    can stop its group. Call it from the thread that lives as long as the child
    should (the signal follows the creating thread: the main thread).
    """
    env = dict(os.environ if env is None else env)
    env[PARENT_ENV] = str(os.getpid())
    return subprocess.Popen([sys.executable, "-S", "-c", _EXEC_SHIM, *args], env=env,
                            stdout=stdout, stderr=stderr, stdin=subprocess.DEVNULL,
                            start_new_session=True)
