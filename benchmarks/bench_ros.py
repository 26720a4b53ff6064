"""Benchmark of `rrbot ros`: command latency, joint_states jitter, fastest RTF that balances.

Everything runs on a private master on 127.0.0.1 owned by this process
(which is also a rospy node); the simulator is ``python -m rrbot_lab.ros.node``
and the balancing client is the student-style rospy script
``rrbot_lab/ros/example_client.py`` run with the system ``/usr/bin/python3``.

Figures
-------
1. **command → effect latency** at RTF 1: wall time from publishing an effort
   on ``/rrbot/joint1_effort_controller/command`` to the first
   ``/rrbot/joint_states`` whose effort shows it. It includes the wait for the
   next 50 Hz sample (uniform over 0-20 ms, mean 10 ms), as on Gazebo.
2. **loop delay** at RTF 1: for a closed-loop client, the sim time from a
   joint_states sample to the command answering it, as the simulator sees it
   (sample → client → command), and how often it is 0, 1, 2… physics steps. The
   simulator is a 1 kHz paced loop like Gazebo's world thread, so this stands in
   for the steps the answer takes there (docs/gazebo-timing.md: 1-2 steps in
   Gazebo; ``GAZEBO_DELAY_S`` is one).
3. **joint_states jitter** at RTF 1: wall-clock spacing of the messages
   received over ``--seconds`` (ideal: 20 ms, no spread).
4. **fastest stabilizing RTF**: the example LQR client from (30°, 45°), one
   run per RTF in ``--rtfs``; a run passes when the arm is upright (|θ| ≤ 1°,
   |θ̇| ≤ 5°/s) from some t ≤ 10 s of sim time on. Also the achieved RTF and
   the loop delay in sim time at each RTF.
5. **simulate_ros** at the default RTF: wall time of a 15 s a2-style LQR run
   and its largest deviation from the physics backend run with the same delay
   (GAZEBO_DELAY_S: the two must agree to rounding).
6. **cost of tf, laser and camera** (``rrbot ros --no-tf/--no-laser/--no-camera``):
   for each set of sensors (subscribed by this process, since camera and laser
   work only for subscribers) the achieved real-time factor when RTF 1 is
   asked and when the simulator runs as fast as it can (``--rtf 1000``), the
   images and scans received per simulated second (30 and 40 declared), and the
   CPU seconds per wall second of the simulator with its children (camera
   process, robot_state_publisher).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_ros.py [--quick] [--sensors-only]``
(prints one line per figure; ``--json`` prints one JSON object instead).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
import xmlrpc.client
from pathlib import Path

import numpy as np
import scipy.linalg as sla

X0 = np.radians([30.0, 45.0, 0.0, 0.0])
SYSTEM_PYTHON = "/usr/bin/python3"


def lqr_gain() -> np.ndarray:
    """LQR, course model at the upward equilibrium, Q = diag(10, 10, 1, 1), R = I."""
    from rrbot_lab.model.numeric import RobotModel

    A, B = RobotModel("course").jacobian(np.zeros(4), np.zeros(2))
    P = sla.solve_continuous_are(A, B, np.diag([10.0, 10, 1, 1]), np.eye(2))
    return B.T @ P


def pct(values, q: float) -> float:
    """Percentile q of values (nan when empty)."""
    return float(np.percentile(values, q)) if len(values) else math.nan


class Graph:
    """A private master in this process, this process as a node, simulators started on it."""

    def __init__(self, work: Path) -> None:
        from rrbot_lab.ros import msgs
        from rrbot_lab.ros.master import ensure_master, free_port
        from rrbot_lab.ros.procs import PARENT_ENV

        self.work = work
        uri = f"http://127.0.0.1:{free_port()}"
        os.environ.update({"ROS_MASTER_URI": uri, "ROS_IP": "127.0.0.1",
                           "ROS_HOME": str(work / "ros"), "RRBOT_CACHE_DIR": str(work / "cache"),
                           PARENT_ENV: str(os.getpid()), "OPENBLAS_NUM_THREADS": "1"})
        self.master = ensure_master(uri)
        path = str(msgs.ensure_generated())
        self.env = dict(os.environ, PYTHONPATH=path)
        import rospy

        rospy.init_node("rrbot_bench", anonymous=True, disable_signals=True)
        self.rospy = rospy
        self.sim: subprocess.Popen | None = None

    def start_sim(self, *args: str) -> subprocess.Popen:
        """Start a simulator (stopping the previous one) and wait for its services."""
        self.stop_sim()
        self.sim = subprocess.Popen([sys.executable, "-m", "rrbot_lab.ros.node", "--quiet", *args],
                                    env=self.env, start_new_session=True)
        import rosgraph

        master = rosgraph.Master("/rrbot_bench")
        deadline = time.monotonic() + 30
        while True:  # until *this* process serves /gazebo's services
            try:
                code, _, pid = xmlrpc.client.ServerProxy(master.lookupNode("/gazebo")).getPid("/b")
                if pid == self.sim.pid and master.lookupService("/gazebo/reset_world"):
                    return self.sim
            except Exception:  # not registered yet
                pass
            if time.monotonic() > deadline or self.sim.poll() is not None:
                raise RuntimeError("the simulator did not start")
            time.sleep(0.05)

    def stop_sim(self) -> None:
        """Stop the running simulator."""
        from rrbot_lab.ros.procs import stop_process

        stop_process(self.sim, grace=10.0)
        self.sim = None

    def close(self) -> None:
        """Stop everything."""
        self.stop_sim()
        self.rospy.signal_shutdown("bench done")
        if self.master is not None:
            self.master.stop()


def latency_and_jitter(g: Graph, *, trials: int, seconds: float) -> dict:
    """Figures 1 and 3 at RTF 1."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    rospy = g.rospy
    g.start_sim()
    lock = threading.Lock()
    arrivals: list[tuple[float, float, float]] = []  # (wall s, stamp s, effort1)

    def cb(m) -> None:
        with lock:
            arrivals.append((time.perf_counter(), m.header.stamp.to_sec(), m.effort[0]))

    sub = rospy.Subscriber("/rrbot/joint_states", JointState, cb, queue_size=500,
                           tcp_nodelay=True)
    pub = rospy.Publisher("/rrbot/joint1_effort_controller/command", Float64, queue_size=10,
                          tcp_nodelay=True)
    while pub.get_num_connections() < 1 or sub.get_num_connections() < 1:
        time.sleep(0.01)
    time.sleep(0.5)
    with lock:
        arrivals.clear()
    time.sleep(seconds)  # jitter window: nothing published
    with lock:
        window = list(arrivals)
    gaps = np.diff([a[0] for a in window])
    rng = np.random.default_rng(1)
    lat = []
    for i in range(trials):
        value = 0.001 * (i + 1)  # N·m, tiny and unique
        time.sleep(rng.uniform(0.0, 0.02))  # random phase against the 50 Hz grid
        with lock:
            n0 = len(arrivals)
        w0 = time.perf_counter()
        pub.publish(value)
        deadline = w0 + 1.0
        while time.perf_counter() < deadline:
            with lock:
                hit = next((a for a in arrivals[n0:] if a[2] == value), None)
            if hit is not None:
                lat.append(hit[0] - w0)
                break
            time.sleep(0.0005)
    sub.unregister()
    pub.unregister()
    g.stop_sim()
    lat_ms = np.array(lat) * 1e3
    return {
        "latency_ms": {"median": pct(lat_ms, 50), "p95": pct(lat_ms, 95), "max": pct(lat_ms, 100),
                       "n": len(lat_ms), "lost": trials - len(lat_ms)},
        "jitter_ms": {"mean_gap": float(gaps.mean() * 1e3), "std": float(gaps.std() * 1e3),
                      "p99_abs_dev": pct(np.abs(gaps - 0.02) * 1e3, 99),
                      "max_abs_dev": float(np.abs(gaps - 0.02).max() * 1e3), "n": len(gaps)},
    }


def lqr_run(g: Graph, rtf: float, K: np.ndarray) -> dict:
    """One example-client LQR run at ``rtf``: stabilized?, achieved RTF, loop delay."""
    traj = g.work / f"traj-{rtf:g}.npz"
    out = g.work / f"lqr-{rtf:g}.json"
    sim = g.start_sim("--rtf", repr(rtf), "--trajectory", str(traj))
    script = importlib.util.find_spec("rrbot_lab.ros.example_client").origin
    w0 = time.perf_counter()
    client = subprocess.run([SYSTEM_PYTHON, script, "--K", ",".join(f"{v:.10g}" for v in K.ravel()),
                             "--duration", "12", "--out", str(out)], env=g.env,
                            capture_output=True, text=True, timeout=120 + 24 / rtf)
    wall = time.perf_counter() - w0
    g.stop_sim()
    del sim
    if client.returncode != 0 or not out.exists():
        return {"rtf": rtf, "stabilized": False, "error": client.stderr.strip()[-200:]}
    log = json.loads(out.read_text())
    t, q, dq = np.array(log["t"]), np.array(log["q"]), np.array(log["dq"])
    up = (np.degrees(np.abs(np.remainder(q + np.pi, 2 * np.pi) - np.pi)).max(axis=1) <= 1.0) & \
         (np.degrees(np.abs(dq)).max(axis=1) <= 5.0)
    bad = np.flatnonzero(~up)
    t_conv = None if (bad.size and bad[-1] == len(t) - 1) else (
        float(t[bad[-1] + 1]) if bad.size else 0.0)
    delays = np.load(traj)["command_delays"] * 1e3 if traj.exists() else np.zeros(0)
    steps, counts = np.unique(np.rint(delays).astype(int), return_counts=True)
    return {"rtf": rtf, "stabilized": t_conv is not None and t_conv <= 10.0, "t_converge": t_conv,
            "achieved_rtf": float((t[-1] - t[0]) / (log["wall"][-1] - log["wall"][0]))
            if len(t) > 1 else None, "client_wall_s": wall,
            "samples_seen": len(t), "samples_sent": int(round(t[-1] * 50)) + 1 if len(t) else 0,
            "max_abs_tau": np.abs(np.array(log["u"])).max(axis=0).round(2).tolist(),
            "loop_delay_sim_ms": {"median": pct(delays, 50), "p95": pct(delays, 95),
                                  "max": pct(delays, 100)},
            # fraction of commands that arrived k ms of sim time (k steps) after their sample
            "loop_delay_steps": {int(k): round(float(c) / max(1, delays.size), 4)
                                 for k, c in zip(steps, counts)}}


def backend_run(K: np.ndarray) -> dict:
    """Figure 5: simulate_ros at the default RTF vs the physics backend."""
    from rrbot_lab.control.linear import StateFeedback
    from rrbot_lab.ros.backend import DEFAULT_RTF, simulate_ros
    from rrbot_lab.sim.physics import simulate_physics

    w0 = time.perf_counter()
    res = simulate_ros(StateFeedback(K), x0=X0, duration=15.0)
    wall = time.perf_counter() - w0
    from rrbot_lab.ros.node import GAZEBO_DELAY_S

    phys = simulate_physics(StateFeedback(K), x0=X0, duration=15.0, delay=GAZEBO_DELAY_S)
    dev = float(np.degrees(np.abs(res.x[:, :2] - phys.x[:, :2])).max())
    return {"rtf": DEFAULT_RTF, "wall_s": wall, "status": res.status, "max_dev_deg": dev,
            "command_delay_sim_ms": {k: (v * 1e3 if isinstance(v, float) else v)
                                     for k, v in res.meta["command_delay_s"].items()}}


#: figure 6: (name, rrbot ros options, topics this process subscribes to)
SENSOR_CASES = [
    ("none", ["--no-camera", "--no-laser", "--no-tf"], ()),
    ("tf", ["--no-camera", "--no-laser"], ()),
    ("laser", ["--no-camera", "--no-tf"], ("laser",)),
    ("camera", ["--no-laser", "--no-tf"], ("camera",)),
    ("all", [], ("laser", "camera")),
]


def _cpu_seconds(pid: int) -> float:
    """utime + stime of a process and its live descendants, s (Linux /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / tick
            for t in Path(f"/proc/{p}/task").iterdir():
                kids = (t / "children").read_text().split()
                todo.extend(int(k) for k in kids)
        except (OSError, IndexError, ValueError):
            continue
    return total


def sensor_cost(g: Graph, *, seconds: float) -> list[dict]:
    """Figure 6: achieved RTF, sensor message rates and CPU per set of sensors."""
    from sensor_msgs.msg import Image, JointState, LaserScan

    rospy = g.rospy
    rows = []
    for name, opts, topics in SENSOR_CASES:
        for rtf in (1.0, 1000.0):
            g.start_sim("--rtf", f"{rtf:g}", "--seed", "1", *opts)
            lock = threading.Lock()
            got = {"js": [], "laser": [], "camera": []}

            def keep(key, lock=lock, got=got):
                def cb(m):
                    with lock:
                        got[key].append((time.perf_counter(), m.header.stamp.to_sec()))
                return cb

            subs = [rospy.Subscriber("/rrbot/joint_states", JointState, keep("js"),
                                     queue_size=100)]
            if "laser" in topics:
                subs.append(rospy.Subscriber("/rrbot/laser/scan", LaserScan, keep("laser"),
                                             queue_size=10))
            if "camera" in topics:
                subs.append(rospy.Subscriber("/rrbot/camera1/image_raw", Image,
                                             keep("camera"), queue_size=2, buff_size=1 << 24))
            deadline = time.monotonic() + 20
            while min(s.get_num_connections() for s in subs) < 1 and time.monotonic() < deadline:
                time.sleep(0.02)
            time.sleep(1.0)  # the camera sets up MuJoCo and GL on its first subscriber
            with lock:
                for v in got.values():
                    v.clear()
            cpu0, w0 = _cpu_seconds(g.sim.pid), time.perf_counter()
            time.sleep(seconds)
            cpu1, w1 = _cpu_seconds(g.sim.pid), time.perf_counter()
            with lock:
                snap = {k: list(v) for k, v in got.items()}
            for s in subs:
                s.unregister()
            js = snap["js"]
            sim_s = js[-1][1] - js[0][1] if len(js) > 1 else math.nan
            wall_s = js[-1][0] - js[0][0] if len(js) > 1 else math.nan
            row = {"sensors": name, "rtf_asked": rtf, "achieved_rtf": sim_s / wall_s,
                   "cpu_per_wall_s": (cpu1 - cpu0) / (w1 - w0), "sim_s": sim_s}
            for key in ("laser", "camera"):
                if key in topics:
                    row[f"{key}_per_sim_s"] = len(snap[key]) / sim_s if sim_s > 0 else math.nan
            rows.append(row)
    g.stop_sim()
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtfs", default="1,2,5,10,20,40,80",
                    help="real-time factors to try the LQR client at")
    ap.add_argument("--trials", type=int, default=100, help="latency trials")
    ap.add_argument("--seconds", type=float, default=10.0, help="jitter window, wall s")
    ap.add_argument("--quick", action="store_true", help="fewer trials, RTFs 1,5,20,80")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--sensors-only", action="store_true",
                    help="only figure 6 (cost of tf, laser and camera)")
    ap.add_argument("--sensor-seconds", type=float, default=6.0,
                    help="figure 6: measuring window per case, wall s")
    args = ap.parse_args()
    if args.quick:
        args.trials, args.seconds, args.rtfs = 30, 3.0, "1,5,20,80"
    from rrbot_lab.ros.backend import ros_available

    ok, why = ros_available()
    if not ok or not os.access(SYSTEM_PYTHON, os.X_OK):
        print(f"bench_ros: skipped: {why or SYSTEM_PYTHON + ' is missing'}", file=sys.stderr)
        return 0
    K = lqr_gain()
    work = Path(tempfile.mkdtemp(prefix="rrbot-bench-ros-"))
    g = Graph(work)
    report: dict = {}
    try:
        report["sensors"] = sensor_cost(g, seconds=args.sensor_seconds)
        if args.sensors_only:
            g.close()
            _print_sensors(report["sensors"], as_json=args.json)
            return 0
        report.update(latency_and_jitter(g, trials=args.trials, seconds=args.seconds))
        runs = [lqr_run(g, float(r), K) for r in args.rtfs.split(",")]
        report["lqr_client"] = runs
        ok = [r for r in runs if r["stabilized"]]
        report["max_stabilizing_rtf"] = max(r["rtf"] for r in ok) if ok else None
        # the simulator runs slower than asked when the machine cannot keep up
        report["max_stabilizing_achieved_rtf"] = max(r["achieved_rtf"] for r in ok) if ok else None
    finally:
        g.close()
    report["simulate_ros"] = backend_run(K)
    if args.json:
        print(json.dumps(report))
        return 0
    lat, jit = report["latency_ms"], report["jitter_ms"]
    print(f"command -> effect latency (RTF 1, {lat['n']} trials): median {lat['median']:.1f} ms, "
          f"p95 {lat['p95']:.1f} ms, max {lat['max']:.1f} ms (includes the wait for the next "
          "20 ms sample)")
    print(f"joint_states jitter (RTF 1, {jit['n']} gaps): mean gap {jit['mean_gap']:.3f} ms, "
          f"std {jit['std']:.3f} ms, p99 |gap-20ms| {jit['p99_abs_dev']:.2f} ms, "
          f"max {jit['max_abs_dev']:.2f} ms")
    for r in report["lqr_client"]:
        if "error" in r:
            print(f"LQR client at RTF {r['rtf']:g}: FAILED ({r['error']})")
            continue
        d = r["loop_delay_sim_ms"]
        print(f"LQR client at RTF {r['rtf']:g}: {'stabilized' if r['stabilized'] else 'FAILED'}"
              f" (t_conv {r['t_converge']}), achieved RTF {r['achieved_rtf']:.1f}, samples "
              f"{r['samples_seen']}/{r['samples_sent']}, loop delay median {d['median']:.0f} / "
              f"p95 {d['p95']:.0f} / max {d['max']:.0f} ms sim (steps: "
              f"{', '.join(f'{k}: {v:.1%}' for k, v in r['loop_delay_steps'].items())}), "
              f"max|tau| {r['max_abs_tau']}")
    print(f"fastest RTF at which the rospy LQR client stabilizes: asked "
          f"{report['max_stabilizing_rtf']}, achieved {report['max_stabilizing_achieved_rtf']:.1f}"
          " (the simulator runs slower than asked when the machine cannot keep up)")
    _print_sensors(report["sensors"], as_json=False)
    b = report["simulate_ros"]
    print(f"simulate_ros (RTF {b['rtf']:g}), 15 s LQR: {b['wall_s']:.1f} s wall, {b['status']}, "
          f"max deviation from the physics backend {b['max_dev_deg']:.2f} deg, command delay "
          f"median {b['command_delay_sim_ms']['median']:.0f} ms sim")
    return 0


def _print_sensors(rows: list[dict], *, as_json: bool) -> None:
    if as_json:
        print(json.dumps({"sensors": rows}))
        return
    for r in rows:
        extra = "".join(f", {k.split('_')[0]} {r[k]:.1f}/sim s" for k in
                        ("laser_per_sim_s", "camera_per_sim_s") if k in r)
        print(f"sensors {r['sensors']:<6} RTF asked {r['rtf_asked']:g}: achieved "
              f"{r['achieved_rtf']:.2f}, CPU {r['cpu_per_wall_s']:.2f} s/s{extra}")


if __name__ == "__main__":
    raise SystemExit(main())
