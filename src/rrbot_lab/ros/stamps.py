"""Sim-time stamps: ``rospy.Time`` of a sim time rounded to the nanosecond.

``rospy.Time.from_sec`` truncates, so ``from_sec(0.14)`` is 139 999 999 ns: one
joint_states sample in four came out 1 ns before its step, and robot_state_publisher,
which skips a stamp not later than the last it published, dropped it from /tf. The
simulators' times are whole numbers of nanoseconds (steps × a step of whole ns), so
rounding gives the exact stamp Gazebo's integer ``common::Time`` would.
"""

from __future__ import annotations

__all__ = ["sim_stamp"]


def sim_stamp(t: float):
    """rospy.Time of sim time ``t`` s rounded to the nanosecond (3.275, not 3.274999999)."""
    import rospy

    ns = round(t * 1e9)
    return rospy.Time(ns // 1_000_000_000, ns % 1_000_000_000)
