"""Child processes that never outlive their parent (the ROS backend and tests start many)."""

from __future__ import annotations

import os
import signal
import subprocess

__all__ = ["PARENT_ENV", "die_with_parent", "stop_process"]

#: a process started with this variable set to its parent's pid dies with that parent
PARENT_ENV = "RRBOT_PARENT_PID"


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
