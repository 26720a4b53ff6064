"""Benchmark of the edit-run loop (issue 15, items 1, 2 and 5): start-up, one run, warm reruns.

Whole processes, as a user starts them, each timed as the median of ``--repeat`` runs
taken round-robin (so a busy moment on the machine hits every command alike):

* baselines: ``python -c pass`` (the interpreter), ``import numpy``, ``import numpy,
  scipy.linalg`` (the floor of an a2-lqr run: its Riccati solver) and ``import
  matplotlib.pyplot`` (what drawing figures costs before the first line is drawn);
* ``rrbot --help``, ``rrbot list``, ``rrbot run a2-lqr --help`` (target < 0.2 s);
* ``rrbot run a2-lqr --json --no-figures`` (target: near the interpreter + NumPy) and
  ``rrbot run a2-lqr --json`` (with its three figures);
* the peer, ``benchmarks/peer_a2_lqr.py``: the same design and 15 s simulation a student
  writes with python-control and SciPy, three figures (target: rrbot at least 2x faster).

Then in one process (item 5, the warm mode of :mod:`rrbot_lab.session`): the first and
the second run of each chosen experiment, and its pure simulation time (the backend's
``simulate`` alone, the controller already built); target: second run < 50 ms + simulation.

Wall and CPU (user + system) time are both shown: on a shared machine CPU time is the steadier.
Children run without ``PYTHONDONTWRITEBYTECODE`` (a user's Python keeps its bytecode cache);
one untimed run of every command comes first (caches warm: bytecode, generated model).
Usage: ``python benchmarks/bench_cli.py [--repeat 7] [--warm a2-lqr,a4-fl]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PEER = Path(__file__).with_name("peer_a2_lqr.py")


def _rrbot() -> list[str]:
    """The ``rrbot`` console script next to this Python, else ``python -m rrbot_lab.cli``."""
    exe = shutil.which("rrbot", path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", "rrbot_lab.cli"]


def _commands(out: Path) -> dict[str, list[str]]:
    rr, py = _rrbot(), sys.executable
    return {
        "python -c pass": [py, "-c", "pass"],
        "python -c 'import numpy'": [py, "-c", "import numpy"],
        "python -c 'import numpy, scipy.linalg'": [py, "-c", "import numpy, scipy.linalg"],
        "python -c 'import matplotlib.pyplot'": [py, "-c", "import matplotlib.pyplot"],
        "rrbot --help": [*rr, "--help"],
        "rrbot list": [*rr, "list"],
        "rrbot run a2-lqr --help": [*rr, "run", "a2-lqr", "--help"],
        "rrbot run a2-lqr --json --no-figures": [*rr, "run", "a2-lqr", "--json", "--no-figures",
                                                 "--quiet", "--out", str(out / "nofig")],
        "rrbot run a2-lqr --json": [*rr, "run", "a2-lqr", "--json", "--quiet", "--out",
                                    str(out / "fig")],
        "peer (python-control + SciPy)": [py, str(PEER), str(out / "peer")],
    }


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _time(cmd: list[str], env: dict, *, keep: dict | None = None) -> tuple[float, float]:
    """(wall s, CPU s: user + system) of one whole process (children run one at a time)."""
    c0, t0 = _cpu_children(), time.perf_counter()
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE if keep is not None else
                       subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall, cpu = time.perf_counter() - t0, _cpu_children() - c0
    if p.returncode != 0:
        raise SystemExit(f"bench_cli: {' '.join(cmd)} failed ({p.returncode}): "
                         f"{p.stderr.strip().splitlines()[-1:]}")
    if keep is not None:
        keep[" ".join(cmd)] = p.stdout
    return wall, cpu


def _same_work(cmds: dict[str, list[str]], out: dict[str, str]) -> str:
    """Both sides designed the same K and saw the same peak torques (the peer prints them)."""
    import json
    import re

    ours = json.loads(out[" ".join(cmds["rrbot run a2-lqr --json"])])
    peer = out[" ".join(cmds["peer (python-control + SciPy)"])]
    k_peer = json.loads(re.search(r"K = (\[\[.*?\]\])", peer).group(1))
    tau_peer = json.loads(re.search(r"max\|tau\| = (\[.*?\])", peer).group(1))
    dk = max(abs(a - b) for ra, rb in zip(ours["design"]["K"], k_peer) for a, b in zip(ra, rb))
    dt = max(abs(a - b) for a, b in zip(ours["max_abs_tau"], tau_peer))
    return (f"same work: |K_rrbot - K_peer| <= {dk:.1e} (peer prints 3 decimals), "
            f"max|tau| differ by {dt:.3f} N·m (peer prints 2 decimals)")


def processes(repeat: int) -> tuple[dict[str, tuple[float, float]], str]:
    """Median (wall, CPU) s of each command as a whole process, and the same-work check."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.setdefault("MPLBACKEND", "Agg")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")  # as rrbot sets it: no BLAS threads for the peer
    with tempfile.TemporaryDirectory() as tmp:
        cmds = _commands(Path(tmp))
        outputs: dict[str, str] = {}
        for cmd in cmds.values():  # untimed: bytecode and generated-model caches written
            _time(cmd, env, keep=outputs)
        same = _same_work(cmds, outputs)
        times: dict[str, list[tuple[float, float]]] = {k: [] for k in cmds}
        for _ in range(repeat):
            for name, cmd in cmds.items():
                times[name].append(_time(cmd, env))
    return {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v))
            for k, v in times.items()}, same


_WARM = r"""
import json, sys, time
t0 = time.perf_counter()
from rrbot_lab.session import Session
import rrbot_lab.experiments.runner as runner
sim_time = {}
real = runner.simulate
def timed(*a, **k):
    t = time.perf_counter(); r = real(*a, **k); sim_time["s"] = time.perf_counter() - t
    return r
runner.simulate = timed
lab = Session()
out = {"import_s": time.perf_counter() - t0}
for exp in sys.argv[1].split(","):
    runs = []
    for _ in range(4):
        t = time.perf_counter(); lab.run(exp); runs.append((time.perf_counter() - t, sim_time["s"]))
    out[exp] = runs
print(json.dumps(out))
"""


def warm(experiments: str) -> dict:
    """First and later runs in one fresh process: (wall s, of which simulation s) per run."""
    import json

    p = subprocess.run([sys.executable, "-c", _WARM, experiments], capture_output=True,
                       text=True, check=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="timed runs per command (median)")
    ap.add_argument("--warm", default="a2-lqr,a3-observer,a6-adaptive",
                    help="experiments for the warm in-process runs")
    args = ap.parse_args()

    both, same = processes(args.repeat)
    load = os.getloadavg()[0]
    print(f"whole processes, median of {args.repeat} (load average {load:.1f} on "
          f"{os.cpu_count()} cores; x = multiple of `python -c pass`):")
    print(f"  {'':<40} {'wall':>8} {'':>7}   {'CPU':>6}")
    for name, (w, c) in both.items():
        print(f"  {name:<40} {w:6.3f} s {w / both['python -c pass'][0]:6.1f} x  "
              f"{c:6.3f} s {c / both['python -c pass'][1]:6.1f} x")
    for which, i in (("wall", 0), ("CPU", 1)):
        t = {k: v[i] for k, v in both.items()}
        print(f"{which}:")
        for name in ("rrbot --help", "rrbot list", "rrbot run a2-lqr --help"):
            print(f"  {name:<40} target < 0.2 s: {'met' if t[name] < 0.2 else 'MISSED'}")
        nofig, numpy = t["rrbot run a2-lqr --json --no-figures"], t["python -c 'import numpy'"]
        floor = t["python -c 'import numpy, scipy.linalg'"]
        print(f"  --no-figures run above the interpreter + NumPy: {nofig - numpy:.3f} s "
              f"(above NumPy + scipy.linalg: {nofig - floor:.3f} s)")
        peer, ours = t["peer (python-control + SciPy)"], t["rrbot run a2-lqr --json"]
        print(f"  peer / rrbot run a2-lqr --json = {peer / ours:.2f}   target >= 2: "
              f"{'met' if peer / ours >= 2 else 'MISSED'}")
    print(f"  {same}")

    w = warm(args.warm)
    imp = w.pop("import_s")
    print(f"\nwarm mode (rrbot_lab.session.Session, one process; import {imp:.3f} s):")
    for exp, runs in w.items():
        (f_wall, f_sim), later = runs[0], runs[1:]
        s_wall = statistics.median(r[0] for r in later)
        s_sim = statistics.median(r[1] for r in later)
        over = s_wall - s_sim
        print(f"  {exp:<12} first {f_wall:6.3f} s (simulation {f_sim:.3f})  later runs "
              f"{s_wall:6.3f} s = simulation {s_sim:.3f} + {over * 1e3:5.1f} ms   "
              f"target < 50 ms: {'met' if over < 0.05 else 'MISSED'}")


if __name__ == "__main__":
    main()
