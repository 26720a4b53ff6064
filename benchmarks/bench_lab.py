"""Benchmark of the main job (issue 7): wall time of `rrbot lab`, with and without --video.

Runs the real command in a subprocess (default backends model,physics, all cores)
and prints the total wall time and each run's own wall time from summary.json.
Target: the default lab under 60 s on a 2-core machine.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def lab(*extra: str) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "rrbot_lab.cli", "lab", "--out", out, "--quiet",
                        *extra], check=False, capture_output=True)
        wall = time.perf_counter() - t0
        return wall, json.loads((Path(out) / "summary.json").read_text())


def main() -> None:
    wall, summary = lab()
    print(f"rrbot lab (model,physics): {wall:.1f} s wall   target < 60 s")
    for phase, t in summary["phase_wall_time_s"].items():
        print(f"  phase {phase:<28} {t:6.2f} s")
    for key, t in sorted(summary["run_wall_time_s"].items(), key=lambda kv: -kv[1]):
        print(f"  {key:<24} {t:6.2f} s")
    print(f"  sum of run times {sum(summary['run_wall_time_s'].values()):.1f} s over "
          f"{len(summary['run_wall_time_s'])} runs")
    wall_v, _ = lab("--video")
    print(f"rrbot lab --video: {wall_v:.1f} s wall (videos add {wall_v - wall:.1f} s)")


if __name__ == "__main__":
    main()
