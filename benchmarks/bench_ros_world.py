"""Benchmark of the world topics and controllers of `rrbot ros`: what /gazebo/link_states at
1 kHz and ros_control's per-step PID cost.

A private master on 127.0.0.1 owned by this process (a rospy node too); the
simulator is ``python -m rrbot_lab.ros.node --duration D`` without camera,
laser and tf (their cost is bench_ros.py's). For each case the simulator runs
``D`` s of sim time and this process reports

* the achieved real-time factor (sim s / wall s) when RTF 1 is asked (can it
  keep Gazebo's pace?) and when it runs as fast as it can (``--rtf 1000``);
* the link_states (and model_states) messages received per simulated second
  (Gazebo's rate: one per physics step, 1000);
* the simulator's CPU seconds per wall second.

Cases: ``off`` (``--world-rate 0``), ``on, nobody listening`` (default: the
plugin publishes to subscribers only), ``link_states subscribed``, ``link+model
states subscribed``, and ``position controllers`` (two PIDs every step, no
world subscriber).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_ros_world.py [--quick] [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


def _setup(tmp: Path) -> tuple[str, dict, object]:
    from rrbot_lab.ros import msgs
    from rrbot_lab.ros.master import ensure_master, free_port

    uri = f"http://127.0.0.1:{free_port()}"
    env = dict(os.environ, ROS_MASTER_URI=uri, ROS_IP="127.0.0.1", ROS_HOME=str(tmp),
               RRBOT_CACHE_DIR=str(tmp / "cache"), OPENBLAS_NUM_THREADS="1")
    os.environ.update({k: env[k] for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOME",
                                          "RRBOT_CACHE_DIR")})
    own = ensure_master(uri)
    msgs.ensure_generated()
    import rospy

    rospy.init_node("bench_world", anonymous=True, disable_signals=True)
    return uri, env, own


def _cpu(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_case(env: dict, *, rtf: float, duration: float, extra: list[str], links: bool,
             models: bool) -> dict:
    """One simulator run; achieved RTF, messages per sim second, CPU per wall second."""
    import rosgraph
    import rospy

    from rrbot_lab.ros import msgs

    gzm, _ = msgs.import_gazebo_msgs()
    counts = {"links": 0, "models": 0}
    lock = threading.Lock()

    def count(key):
        def cb(_msg):
            with lock:
                counts[key] += 1
        return cb

    from rosgraph_msgs.msg import Clock

    clock = [0.0]

    def on_clock(m):
        clock[0] = m.clock.to_sec()

    subs = [rospy.Subscriber("/clock", Clock, on_clock, queue_size=1)]
    if links:
        subs.append(rospy.Subscriber("/gazebo/link_states", gzm.LinkStates, count("links"),
                                     queue_size=None, tcp_nodelay=True))
    if models:
        subs.append(rospy.Subscriber("/gazebo/model_states", gzm.ModelStates, count("models"),
                                     queue_size=None, tcp_nodelay=True))
    proc = subprocess.Popen([sys.executable, "-m", "rrbot_lab.ros.node", "--paused",
                             "--duration", str(duration), "--rtf", str(rtf), "--no-camera",
                             "--no-laser", "--no-tf", "--quiet", *extra], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        master = rosgraph.Master("/bench_world")
        deadline = time.monotonic() + 60
        while True:
            try:
                if "/gazebo/unpause_physics" in {s[0] for s in master.getSystemState()[2]}:
                    break
            except Exception:
                pass
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError(f"the simulator did not start: {proc.stderr.read()[-500:]}")
            time.sleep(0.05)
        for s in subs:
            while s.get_num_connections() < 1:
                time.sleep(0.01)
        time.sleep(0.3)
        from std_srvs.srv import Empty

        rospy.wait_for_service("/gazebo/unpause_physics", 10)
        rospy.ServiceProxy("/gazebo/unpause_physics", Empty)()
        samples = []  # (wall s, sim s, cpu s, link count, model count), while running
        while proc.poll() is None:
            try:
                cpu = _cpu(proc.pid)
            except (OSError, IndexError):
                break
            with lock:
                samples.append((time.perf_counter(), clock[0], cpu, counts["links"],
                                counts["models"]))
            time.sleep(0.02)
        # the steady part: from 10 % to 90 % of the run (start-up and shutdown left out)
        mid = [x for x in samples if 0.1 * duration <= x[1] <= 0.9 * duration]
        if len(mid) < 2:
            raise RuntimeError("too few samples; run longer")
        a, b = mid[0], mid[-1]
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        for s in subs:
            s.unregister()
    wall, sim = b[0] - a[0], b[1] - a[1]
    return {"achieved_rtf": sim / wall, "link_states_per_sim_s": (b[3] - a[3]) / sim,
            "model_states_per_sim_s": (b[4] - a[4]) / sim, "cpu_per_wall_s": (b[2] - a[2]) / wall}


CASES = [
    ("off (--world-rate 0)", ["--world-rate", "0"], False, False),
    ("on, nobody listening", [], False, False),
    ("link_states subscribed", [], True, False),
    ("link+model states subscribed", [], True, True),
    ("position controllers", ["--controllers", "position", "--world-rate", "0"], False, False),
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        _, env, own = _setup(Path(tmp))
        out = {}
        try:
            for rtf, duration in ((1.0, 2.0 if args.quick else 5.0),
                                  (1000.0, 5.0 if args.quick else 20.0)):
                for name, extra, links, models in CASES:
                    r = run_case(env, rtf=rtf, duration=duration, extra=extra, links=links,
                                 models=models)
                    out[f"rtf {rtf:g}: {name}"] = r
                    if not args.json:
                        print(f"asked RTF {rtf:>6g} | {name:<30} | achieved RTF "
                              f"{r['achieved_rtf']:6.2f} | link_states/sim s "
                              f"{r['link_states_per_sim_s']:7.1f} | model_states/sim s "
                              f"{r['model_states_per_sim_s']:7.1f} | CPU/wall "
                              f"{r['cpu_per_wall_s']:.2f}", flush=True)
        finally:
            import rospy

            rospy.signal_shutdown("bench done")
            if own is not None:
                own.stop()
    if args.json:
        print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
