"""Benchmark of the physics backend against a bare MuJoCo loop measured in the same run.

10 s of simulated time at 1 kHz physics (10 000 steps of 1 ms), a Python PD
controller sampled at 50 Hz (the course's Gazebo rate) and at 1 kHz. Each
figure is the best of ``--repeat`` runs (``timeit``'s convention: the minimum
is the least disturbed by other processes on a shared machine). Targets
(issue 3): at 50 Hz the backend costs at most 1.5x the bare loop, and a 10 s
run is at least 100x faster than real time.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_physics.py``
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from rrbot_lab.control.base import Controller
from rrbot_lab.sim.physics import load_mujoco_model, simulate_physics

DURATION = 10.0  # s of simulated time
TIMESTEP = 0.001  # s, 1 kHz physics
N_STEPS = round(DURATION / TIMESTEP)
X0 = np.radians([30.0, 45.0, 0.0, 0.0])
TARGET_RATIO_50HZ = 1.5  # backend / bare loop, issue 3
TARGET_RTF = 100.0  # simulated s per wall s, issue 3


class PD(Controller):
    """u = −K x: a plain Python/NumPy controller (the cost a student's controller has)."""

    K = np.array([[60.0, 20.0, 15.0, 5.0], [20.0, 15.0, 5.0, 3.0]])

    def output(self, t, y, z):  # noqa: D102
        return -self.K @ y


def best_interleaved(fns: dict, repeat: int) -> dict[str, float]:
    """Smallest wall time (s) of each function over ``repeat`` rounds, run in turn.

    Interleaving the candidates round by round exposes them to the same load,
    so their ratios stay meaningful on a busy machine.
    """
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {k: min(v) for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15, help="runs per figure (best is kept)")
    args = ap.parse_args()

    model = load_mujoco_model(timestep=TIMESTEP)
    data = mujoco.MjData(model)

    def bare_loop() -> None:
        mujoco.mj_resetData(model, data)
        data.qpos[:] = X0[:2]
        for _ in range(N_STEPS):
            mujoco.mj_step(model, data)

    def bare_nstep() -> None:
        mujoco.mj_resetData(model, data)
        data.qpos[:] = X0[:2]
        mujoco.mj_step(model, data, nstep=N_STEPS)

    def backend(rate: float):
        return lambda: simulate_physics(PD(), x0=X0, duration=DURATION, rate_hz=rate,
                                        timestep=TIMESTEP)

    backend(50.0)()  # warm-up: imports, first compile
    best = best_interleaved({"bare": bare_loop, "nstep": bare_nstep, 50.0: backend(50.0),
                             1000.0: backend(1000.0)}, args.repeat)
    t_bare, t_nstep = best["bare"], best["nstep"]
    print(f"physics backend benchmark: {DURATION:g} s simulated, {N_STEPS} steps of "
          f"{TIMESTEP * 1e3:g} ms, best of {args.repeat} interleaved rounds")
    print(f"  bare mj_step Python loop   : {t_bare * 1e3:8.2f} ms  RTF {DURATION / t_bare:6.0f}x")
    print(f"  bare mj_step(nstep=10000)  : {t_nstep * 1e3:8.2f} ms  RTF {DURATION / t_nstep:6.0f}x")
    ok = True
    for rate in (50.0, 1000.0):
        t = best[rate]
        ratio, rtf = t / t_bare, DURATION / t
        line = (f"  simulate_physics @ {rate:4.0f} Hz: {t * 1e3:8.2f} ms  RTF {rtf:6.0f}x  "
                f"ratio to bare loop {ratio:5.2f} (to nstep {t / t_nstep:5.2f})")
        if rate == 50.0:
            met = ratio <= TARGET_RATIO_50HZ and rtf >= TARGET_RTF
            ok &= met
            line += (f"  [{'met' if met else 'MISSED'}: ratio <= {TARGET_RATIO_50HZ}, "
                     f"RTF >= {TARGET_RTF:g}]")
        print(line)
    print("targets met" if ok else "targets MISSED")


if __name__ == "__main__":
    main()
