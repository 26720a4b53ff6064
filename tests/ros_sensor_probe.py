#!/usr/bin/env python3
"""A system-python ROS client for tests/test_ros_sensors.py (not a test module).

Usage: ``/usr/bin/python3 ros_sensor_probe.py CONFIG.json OUT`` (OUT.json, OUT.npz).

For each configuration in CONFIG (``{"configs": [{"q": [q1, q2], "u": [u1, u2]}, …]}``):
hold the efforts ``u``, ``/gazebo/set_model_configuration`` to ``q``, then take
the first laser scan and two camera images stamped at least 60 ms of sim time
later, the joint_states at (or just before) those stamps, and the tf2
transforms world → link3, camera_link_optical, hokuyo_link at the scan's
stamp, from a real ``tf2_ros.TransformListener``. Then it collects every image and
scan stamp, one camera_info, and checks ``/rosout_agg`` for the warning that a
``/gazebo/clear_joint_forces`` call with an unknown joint makes. Everything
is written to OUT.json; the images to OUT.npz.
"""

import json
import sys
import threading
import time

import numpy as np
import rospy
import tf2_ros
from gazebo_msgs.srv import JointRequest, SetModelConfiguration
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import CameraInfo, Image, JointState, LaserScan
from std_msgs.msg import Float64
from tf2_msgs.msg import TFMessage

FRAMES = ("link3", "camera_link_optical", "hokuyo_link")
UNKNOWN_JOINT = "no_such_joint_probe"


def main():
    cfg = json.loads(open(sys.argv[1]).read())
    out = sys.argv[2]
    rospy.init_node("sensor_probe", anonymous=True, disable_signals=True)
    lock = threading.Lock()
    js = []  # (stamp ns, [q1, q2])
    scans = []  # (stamp ns, msg)
    images = []  # (stamp ns, msg), newest 12 kept
    img_stamps = []
    info = []
    logs = []
    tf_stamps = set()  # stamps robot_state_publisher published joint transforms with

    def on_tf(m):
        with lock:
            tf_stamps.update(t.header.stamp.to_nsec() for t in m.transforms)

    def on_js(m):
        with lock:
            js.append((m.header.stamp.to_nsec(), list(m.position)))

    def on_scan(m):
        with lock:
            scans.append((m.header.stamp.to_nsec(), m))

    def on_img(m):
        with lock:
            img_stamps.append(m.header.stamp.to_nsec())
            images.append((m.header.stamp.to_nsec(), m))
            del images[:-12]

    def on_info(m):
        with lock:
            if not info:
                info.append(m)

    def on_log(m):
        with lock:
            logs.append((m.name, int(m.level), m.msg))

    buf = tf2_ros.Buffer(cache_time=rospy.Duration(120))
    tf2_ros.TransformListener(buf)
    subs = [rospy.Subscriber("/rrbot/joint_states", JointState, on_js, queue_size=100),
            rospy.Subscriber("/rrbot/laser/scan", LaserScan, on_scan, queue_size=10),
            rospy.Subscriber("/rrbot/camera1/image_raw", Image, on_img, queue_size=2,
                             buff_size=1 << 24),
            rospy.Subscriber("/rrbot/camera1/camera_info", CameraInfo, on_info, queue_size=2),
            rospy.Subscriber("/rosout_agg", Log, on_log, queue_size=100),
            rospy.Subscriber("/tf", TFMessage, on_tf, queue_size=100)]
    pubs = [rospy.Publisher(f"/rrbot/joint{j}_effort_controller/command", Float64,
                            queue_size=1, latch=True) for j in (1, 2)]
    deadline = time.time() + 20
    while time.time() < deadline and (min(s.get_num_connections() for s in subs) < 1
                                      or min(p.get_num_connections() for p in pubs) < 1):
        time.sleep(0.02)
    rospy.wait_for_service("/gazebo/set_model_configuration", timeout=20)
    set_cfg = rospy.ServiceProxy("/gazebo/set_model_configuration", SetModelConfiguration)

    def q_at(stamp):
        """joint_states q at the newest stamp <= stamp (and that stamp)."""
        with lock:
            before = [(s, q) for s, q in js if s <= stamp]
        return before[-1] if before else (None, None)

    results = {"configs": []}
    no_camera = False
    for c in cfg["configs"]:
        for p, u in zip(pubs, c["u"]):
            p.publish(float(u))
        time.sleep(0.1)
        ok = set_cfg("rrbot", "", ["joint1", "joint2"], c["q"]).success
        t_set = rospy.get_rostime().to_nsec()
        after = t_set + 60_000_000
        deadline = time.time() + 15
        scan = imgs = None
        while time.time() < deadline:
            time.sleep(0.02)
            with lock:
                scan = next(((s, m) for s, m in scans if s > after), None)
                imgs = [(s, m) for s, m in images if s > after][:2]
            if scan is not None and (len(imgs) == 2 or (no_camera and not img_stamps)):
                break
        no_camera = not img_stamps  # none at all so far: no GL for the camera, do not wait
        rec = {"q_set": c["q"], "set_ok": ok}
        if scan is not None:
            s, m = scan
            js_s, q = q_at(s)
            rec.update(scan_stamp=s, scan_js_stamp=js_s, scan_q=q,
                       ranges=[float(r) for r in m.ranges], angle_min=m.angle_min,
                       angle_max=m.angle_max, angle_increment=m.angle_increment,
                       range_min=m.range_min, range_max=m.range_max, frame_id=m.header.frame_id,
                       n_intensities=len(m.intensities), time_increment=m.time_increment)
            # tf at a joint_states stamp robot_state_publisher published (no interpolation)
            deadline = time.time() + 5
            tf_s = tf_q = None
            while tf_s is None and time.time() < deadline:
                with lock:
                    tf_s, tf_q = next(((st, qq) for st, qq in js if st > after
                                       and st in tf_stamps), (None, None))
                time.sleep(0.02)
            rec.update(tf_stamp=tf_s, tf_q=tf_q)
            tf = {}
            for frame in FRAMES:
                try:
                    t = buf.lookup_transform("world", frame, rospy.Time(0, tf_s or 0),
                                             rospy.Duration(5))
                    tr, ro = t.transform.translation, t.transform.rotation
                    tf[frame] = [tr.x, tr.y, tr.z, ro.x, ro.y, ro.z, ro.w]
                except Exception as exc:  # noqa: BLE001 - reported to the test
                    tf[frame] = str(exc)
            rec["tf"] = tf
        rec["images"] = []
        for s, m in imgs or []:
            js_s, q = q_at(s)
            key = f"img{len(results['configs'])}_{len(rec['images'])}"
            np.save(f"{out}.{key}.npy",
                    np.frombuffer(m.data, dtype=np.uint8).reshape(m.height, m.width, -1))
            rec["images"].append({"stamp": s, "js_stamp": js_s, "q": q, "key": key,
                                  "encoding": m.encoding, "step": m.step,
                                  "frame_id": m.header.frame_id, "width": m.width,
                                  "height": m.height})
        results["configs"].append(rec)
    for p in pubs:
        p.publish(0.0)
    # /rosout aggregation: a warning of the simulator's, caused now
    rospy.wait_for_service("/gazebo/clear_joint_forces", timeout=10)
    rospy.ServiceProxy("/gazebo/clear_joint_forces", JointRequest)(UNKNOWN_JOINT)
    deadline = time.time() + 10
    while time.time() < deadline:
        with lock:
            hit = [x for x in logs if UNKNOWN_JOINT in x[2]]
        if hit:
            break
        time.sleep(0.02)
    with lock:
        results["rosout"] = [x for x in logs if UNKNOWN_JOINT in x[2]]
        results["img_stamps"] = list(img_stamps)
        results["scan_stamps"] = [s for s, _ in scans]
        results["clock_end"] = rospy.get_rostime().to_nsec()
        first = min(tf_stamps) if tf_stamps else 0
        seen = [st for st, _ in js if st >= first]
        results["js_stamps"] = [st for st, _ in js]
        results["tf_share_of_joint_states"] = (
            sum(st in tf_stamps for st in seen) / len(seen) if seen else 0.0)
        if info:
            m = info[0]
            results["camera_info"] = {"K": list(m.K), "P": list(m.P), "R": list(m.R),
                                      "D": list(m.D), "width": m.width, "height": m.height,
                                      "frame_id": m.header.frame_id,
                                      "distortion_model": m.distortion_model,
                                      "stamp": m.header.stamp.to_nsec()}
    with open(out + ".json", "w") as fh:
        json.dump(results, fh)
    rospy.signal_shutdown("done")


if __name__ == "__main__":
    main()
