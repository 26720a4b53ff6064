#!/usr/bin/env python3
"""A course-style rospy script with NumPy and SciPy (for tests/test_ros_sensors.py).

Usage: ``/usr/bin/python3 ros_course_numpy_client.py A_JSON B_JSON OUT.json``

As the course's LQR scripts do: K from ``scipy.linalg.solve_continuous_are``
(Q = diag(10, 10, 1, 1), R = I) on the upward linearization (A, B), the arm
set to (5°, −5°), then ``u = −K x`` with NumPy in every joint_states callback
for 3 s of sim time. Writes the final joint angles and which numpy it used.
"""

import json
import sys
import threading
import time

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import rospy  # noqa: E402
import scipy.linalg  # noqa: E402
from gazebo_msgs.srv import SetModelConfiguration  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

A = np.array(json.loads(sys.argv[1]))
B = np.array(json.loads(sys.argv[2]))
P = scipy.linalg.solve_continuous_are(A, B, np.diag([10.0, 10.0, 1.0, 1.0]), np.eye(2))
K = B.T @ P
rospy.init_node("course_lqr", anonymous=True, disable_signals=True)
pubs = [rospy.Publisher(f"/rrbot/joint{j}_effort_controller/command", Float64, queue_size=1,
                        tcp_nodelay=True) for j in (1, 2)]
lock = threading.Lock()
seen = []


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def on_state(msg):
    x = np.concatenate([wrap(np.array(msg.position)), np.array(msg.velocity)])
    u = -K @ x
    pubs[0].publish(float(u[0]))
    pubs[1].publish(float(u[1]))
    with lock:
        seen.append((msg.header.stamp.to_sec(), x[:2].tolist()))


rospy.wait_for_service("/gazebo/set_model_configuration", timeout=20)
while min(p.get_num_connections() for p in pubs) < 1:
    time.sleep(0.01)
rospy.ServiceProxy("/gazebo/set_model_configuration", SetModelConfiguration)(
    "rrbot", "", ["joint1", "joint2"], np.radians([5.0, -5.0]).tolist())
sub = rospy.Subscriber("/rrbot/joint_states", JointState, on_state, queue_size=1,
                       tcp_nodelay=True)
deadline = time.time() + 30
while time.time() < deadline:
    with lock:
        if len(seen) > 1 and seen[-1][0] - seen[0][0] >= 3.0:
            break
    time.sleep(0.02)
sub.unregister()
for p in pubs:
    p.publish(0.0)
with lock:
    out = {"q_end": seen[-1][1], "samples": len(seen), "numpy_file": np.__file__,
           "python": sys.executable}
with open(sys.argv[3], "w") as fh:
    json.dump(out, fh)
rospy.signal_shutdown("done")
