"""Benchmark of ``rrbot view --ros``: latency from a published joint state to the frame drawn.

A private master on 127.0.0.1 runs in this process (``ensure_master``), which is
also a rospy node publishing ``/rrbot/joint_states`` at ``--rate`` Hz (default
50, Gazebo's joint_state_controller) with ``header.stamp`` = the wall clock
(no ``/use_sim_time``), a swinging (θ1, θ2) so every frame differs. A real
``rrbot view --ros`` subscribes; its page is opened in headless Chromium
(SwiftShader WebGL, the same flags as tests/test_view.py). The page records,
for each sample it draws, ``Date.now() − stamp`` right after
``renderer.render()`` returned (both clocks are this machine's wall clock,
1 ms resolution). So the figure is publish → rospy → view process → SSE →
browser → three.js render call; the compositor's present (≤ one display
frame) is not in it.

Figures: median, 95th percentile and maximum latency (ms) over ``--seconds``;
the page's drawn frames per second; the share of samples drawn (a slow frame
draws several samples at once: the latest pose wins, the others still count).
Also the receive → drawn part (``Date.now() − recv``, recv stamped by the view).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_view.py [--seconds 10]
[--rate 50] [--viewport 960x660] [--json]``. Target: median under 100 ms at 50 Hz.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox",
                 "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--viewport", default="960x660")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    width, height = (int(v) for v in a.viewport.split("x"))

    from rrbot_lab.ros.master import ensure_master, free_port

    uri = f"http://127.0.0.1:{free_port()}"
    tmp = tempfile.mkdtemp(prefix="bench-view-")
    env = {**os.environ, "ROS_MASTER_URI": uri, "ROS_IP": "127.0.0.1",
           "ROS_HOME": os.path.join(tmp, "ros_home"), "OPENBLAS_NUM_THREADS": "1"}
    env.pop("ROS_HOSTNAME", None)
    os.environ.update({k: env[k] for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOME")})
    master = ensure_master(uri, rosout=False)
    import rospy
    from sensor_msgs.msg import JointState

    rospy.init_node("bench_view_publisher", anonymous=True, disable_signals=True)
    pub = rospy.Publisher("/rrbot/joint_states", JointState, queue_size=10, tcp_nodelay=True)
    err = open(os.path.join(tmp, "view.err"), "w")  # noqa: SIM115 - closed below
    view = subprocess.Popen([sys.executable, "-m", "rrbot_lab.cli", "view", "--ros"],
                            env=env, stderr=err, stdout=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        url = None
        while url is None:
            text = open(err.name).read()
            m = re.match(r"rrbot view: (\S+)\n", text)
            if m:
                url = m.group(1)
            elif view.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"rrbot view did not start: {text}")
            time.sleep(0.05)
        from playwright.sync_api import sync_playwright

        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True,
                                         args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(url)
            page.wait_for_function("window.rrbotView && window.rrbotView.ready", timeout=30000)
            while pub.get_num_connections() < 1:
                time.sleep(0.05)
            msg = JointState()
            msg.name = ["joint1", "joint2"]
            period = 1.0 / a.rate
            n_pub = 0

            def publish_for(seconds: float) -> None:
                nonlocal n_pub
                t0 = time.perf_counter()
                k = 0
                while time.perf_counter() - t0 < seconds:
                    target = t0 + k * period
                    now = time.perf_counter()
                    if target > now:
                        time.sleep(target - now)
                    s = k * period
                    msg.header.stamp = rospy.Time.from_sec(time.time())
                    msg.position = [0.8 * math.sin(2.0 * s), 0.6 * math.cos(1.3 * s)]
                    msg.velocity = [1.6 * math.cos(2.0 * s), -0.78 * math.sin(1.3 * s)]
                    msg.effort = [0.0, 0.0]
                    pub.publish(msg)
                    k += 1
                    n_pub += 1

            publish_for(1.0)  # warm-up: connection, first frames, JIT
            page.evaluate("rrbotView.latencies = []; rrbotView.recvLatencies = [];"
                          "rrbotView.cost = {plots: 0, render: 0, n: 0};"
                          "rrbotView._f0 = rrbotView.frames; rrbotView._s0 = rrbotView.liveSamples")
            f_wall = time.perf_counter()
            n0 = n_pub
            publish_for(a.seconds)
            time.sleep(0.3)
            wall = time.perf_counter() - f_wall
            res = page.evaluate("({lat: rrbotView.latencies, recv: rrbotView.recvLatencies,"
                                " frames: rrbotView.frames - rrbotView._f0,"
                                " samples: rrbotView.liveSamples - rrbotView._s0,"
                                " cost: rrbotView.cost})")
            browser.close()
        lat = np.array(res["lat"]) * 1000.0
        recv = np.array(res["recv"]) * 1000.0
        out = {
            "rate_hz": a.rate, "seconds": a.seconds, "viewport": a.viewport,
            "published": n_pub - n0, "received": res["samples"], "drawn": int(lat.size),
            "latency_ms": {"median": float(np.median(lat)), "p95": float(np.percentile(lat, 95)),
                           "max": float(np.max(lat))},
            "receive_to_drawn_ms": {"median": float(np.median(recv)),
                                    "p95": float(np.percentile(recv, 95))},
            "frames_per_s": res["frames"] / wall,
            # the page's own JS per drawn frame: plots (canvas 2D) and three.js's render call
            "page_ms_per_frame": {k: res["cost"][k] / max(1, res["cost"]["n"])
                                  for k in ("plots", "render")},
        }
    finally:
        view.terminate()
        view.wait(10)
        err.close()
        rospy.signal_shutdown("bench done")
        if master is not None:
            master.stop()
    if a.json:
        print(json.dumps(out))
    else:
        L = out["latency_ms"]
        R = out["receive_to_drawn_ms"]
        print(f"rrbot view --ros at {a.rate:g} Hz, {a.viewport}, {a.seconds:g} s: published → "
              f"drawn median {L['median']:.1f} ms, p95 {L['p95']:.1f} ms, max {L['max']:.1f} ms "
              f"(view received → drawn median {R['median']:.1f} ms); "
              f"{out['frames_per_s']:.1f} frames/s (page JS per frame: plots "
              f"{out['page_ms_per_frame']['plots']:.1f} ms, render "
              f"{out['page_ms_per_frame']['render']:.1f} ms); "
              f"{out['received']}/{out['published']} samples received")
    return 0


if __name__ == "__main__":
    sys.exit(main())
