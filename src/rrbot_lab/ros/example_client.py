#!/usr/bin/env python3
"""A student-style rospy script: put the RRBot at (30°, 45°) and balance it upright with u = −K x.

It needs only rospy, std_msgs, sensor_msgs, std_srvs and gazebo_msgs (no
NumPy, nothing from rrbot_lab), so it runs with the system ``/usr/bin/python3``
against ``rrbot ros`` exactly as it would against Gazebo + ros_control::

    $ rrbot ros &
    $ eval "$(rrbot ros --print-env)"
    $ /usr/bin/python3 "$(rrbot ros --example-client)" --K 37.84,8.91,13.73,3.76,7.30,9.78,3.21,2.37

Steps: pause physics, set the configuration (velocities are zeroed), wait for
the topic connections, unpause, then in every ``/rrbot/joint_states``
callback publish ``u = −K [wrap(q), q̇]`` on the two effort topics. After
``--duration`` seconds of sim time it zeroes the commands and, with
``--out FILE.json``, writes what it saw (t, q, dq, u, wall-clock time).
"""

import argparse
import json
import math
import sys
import threading
import time

import rospy
from gazebo_msgs.srv import SetModelConfiguration
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Empty


def wrap(a):
    """Angle wrapped to [−π, π], rad."""
    return math.remainder(a, 2 * math.pi)


def main(argv=None):
    """Parse options, run the balance law, return the exit status."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--K", required=True, help="8 gains, row-major 2x4 (N·m/rad, N·m·s/rad)")
    p.add_argument("--q0", default="30,45", help="initial joint angles, degrees (default 30,45)")
    p.add_argument("--duration", type=float, default=10.0, help="sim seconds to run (default 10)")
    p.add_argument("--out", default=None, help="write the samples seen to this JSON file")
    p.add_argument("--no-setup", action="store_true",
                   help="do not pause/set the configuration/unpause (use the robot as it is)")
    a = p.parse_args(rospy.myargv(sys.argv[1:] if argv is None else argv))
    k = [float(v) for v in a.K.split(",")]
    if len(k) != 8:
        p.error(f"--K needs 8 numbers, got {len(k)}")
    K = [k[:4], k[4:]]
    q0 = [math.radians(float(v)) for v in a.q0.split(",")]

    rospy.init_node("lqr_client", anonymous=True)
    pubs = [rospy.Publisher(f"/rrbot/joint{i}_effort_controller/command", Float64,
                            queue_size=1, tcp_nodelay=True) for i in (1, 2)]
    log = {"t": [], "q": [], "dq": [], "u": [], "wall": []}
    done = threading.Event()
    start = []

    def on_state(msg):
        if done.is_set():
            return
        i1, i2 = msg.name.index("joint1"), msg.name.index("joint2")
        q = [msg.position[i1], msg.position[i2]]
        dq = [msg.velocity[i1], msg.velocity[i2]]
        x = [wrap(q[0]), wrap(q[1]), dq[0], dq[1]]
        u = [-sum(kk * xx for kk, xx in zip(row, x)) for row in K]
        pubs[0].publish(u[0])
        pubs[1].publish(u[1])
        t = msg.header.stamp.to_sec()
        if not start:
            start.append(t)
        log["t"].append(t - start[0])
        log["q"].append(q)
        log["dq"].append(dq)
        log["u"].append(u)
        log["wall"].append(time.time())
        if t - start[0] >= a.duration:
            done.set()

    if not a.no_setup:
        rospy.wait_for_service("/gazebo/set_model_configuration", timeout=30)
        rospy.ServiceProxy("/gazebo/pause_physics", Empty)()
        res = rospy.ServiceProxy("/gazebo/set_model_configuration", SetModelConfiguration)(
            model_name="rrbot", urdf_param_name="robot_description",
            joint_names=["joint1", "joint2"], joint_positions=q0)
        if not res.success:
            print(f"set_model_configuration failed: {res.status_message}", file=sys.stderr)
            return 1
    sub = rospy.Subscriber("/rrbot/joint_states", JointState, on_state, queue_size=1,
                           tcp_nodelay=True)
    deadline = time.monotonic() + 30
    while (sub.get_num_connections() < 1 or min(pp.get_num_connections() for pp in pubs) < 1):
        if time.monotonic() > deadline or rospy.is_shutdown():
            print("could not connect to the simulator's topics", file=sys.stderr)
            return 1
        time.sleep(0.01)
    if not a.no_setup:
        rospy.ServiceProxy("/gazebo/unpause_physics", Empty)()
    while not done.wait(0.05):
        if rospy.is_shutdown():
            return 1
    for pp in pubs:
        pp.publish(0.0)
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(log, fh)
    time.sleep(0.1)  # let the zero commands leave before the sockets close
    return 0


if __name__ == "__main__":
    sys.exit(main())
