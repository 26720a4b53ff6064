"""Benchmark of the foundation (issue 2): derivation, cached load, passive simulation.

Prints figures; ratios are against baselines measured in the same run:

* cold derivation: SymPy derivation + code generation, in a fresh process with an
  empty cache (target < 2 s);
* warm load: loading the cached generated model in a fresh process, NumPy already
  imported (target < 50 ms);
* passive 10 s simulation from (30°, 45°, 0, 0): the model backend against a naive
  baseline, ``sympy.lambdify`` of the symbolic f with ``scipy.integrate.solve_ivp``
  RK45 at the same tolerances (target ≥ 10× faster at equal accuracy; accuracy is
  the final-state error against a reference run at rtol 1e-13).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

X0 = np.radians([30.0, 45.0, 0.0, 0.0])
RTOL, ATOL = 1e-8, 1e-10


def _in_fresh_process(code: str, cache: str) -> float:
    env = dict(os.environ, RRBOT_CACHE_DIR=cache)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    with tempfile.TemporaryDirectory() as cache:
        cold = _in_fresh_process(
            "import time; t=time.perf_counter(); from rrbot_lab.model.codegen import load_source;"
            " load_source(); print(time.perf_counter()-t)", cache)
        warm = min(_in_fresh_process(
            "import numpy, time; t=time.perf_counter(); from rrbot_lab.model.numeric import "
            "RobotModel; RobotModel('course'); print(time.perf_counter()-t)", cache)
            for _ in range(3))
    print(f"cold derivation + codegen (fresh process, empty cache): {cold:.3f} s   target < 2 s")
    print(f"warm model load (fresh process, cached):                {warm * 1e3:.1f} ms  "
          "target < 50 ms")

    import sympy as sp
    from scipy.integrate import solve_ivp

    from rrbot_lab.control.base import ZeroController
    from rrbot_lab.model.symbolic import derive
    from rrbot_lab.params import course
    from rrbot_lab.sim.model_backend import simulate_model

    s = derive()
    p = course()
    vals = {s.p(n): getattr(p, n) for n in ("l1", "r1", "r2", "m1", "m2", "I1", "I2",
                                            "damping1", "damping2", "g")}
    f_num = s.f.subs(vals)
    naive_f = sp.lambdify((s.x, s.u), f_num, "numpy")
    t_eval = np.linspace(0, 10, 1001)

    def naive():
        return solve_ivp(lambda t, x: naive_f(x, [0.0, 0.0]).ravel(), (0, 10), X0,
                         method="RK45", rtol=RTOL, atol=ATOL, t_eval=t_eval)

    def ours(compiled=True):
        return simulate_model(ZeroController(), params="course", x0=X0, duration=10.0,
                              rtol=RTOL, atol=ATOL, max_step=np.inf, use_compiled=compiled)

    ref = simulate_model(ZeroController(), params="course", x0=X0, duration=10.0, rtol=1e-13,
                         atol=1e-15).x[-1]

    def best(fn, n=3):
        times, res = [], None
        for _ in range(n):
            t0 = time.perf_counter()
            res = fn()
            times.append(time.perf_counter() - t0)
        return min(times), res

    t_naive, r_naive = best(naive)
    t_ours, r_ours = best(ours)
    t_py, r_py = best(lambda: ours(False))
    err_naive = np.max(np.abs(r_naive.y[:, -1] - ref))
    err_ours = np.max(np.abs(r_ours.x[-1] - ref))
    print(f"passive 10 s, naive lambdify + solve_ivp RK45: {t_naive * 1e3:7.1f} ms  "
          f"final-state error {err_naive:.2e}  ({r_naive.nfev} evaluations)")
    print(f"passive 10 s, rrbot model backend (DP45, C):   {t_ours * 1e3:7.1f} ms  "
          f"final-state error {err_ours:.2e}  ({r_ours.meta['n_evals']} evaluations)")
    err_py = np.max(np.abs(r_py.x[-1] - ref))
    print(f"passive 10 s, same method in pure Python:      {t_py * 1e3:7.1f} ms  "
          f"final-state error {err_py:.2e}  ({r_py.meta['n_evals']} evaluations)")
    print(f"speed-up: {t_naive / t_ours:.1f}x   target >= 10x at equal accuracy")


if __name__ == "__main__":
    main()
