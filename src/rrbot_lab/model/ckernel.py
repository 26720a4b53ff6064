"""A compiled Dormand–Prince 5(4) kernel for the robot under constant torque.

The accelerations are the generated C translation of the symbolic model
(``C_ACCEL`` in the generated module, the same common-subexpression form as
the Python ``accel``); the integrator is the same method, tableau, error
norm, step control and dense output as :func:`rrbot_lab.sim.ode.dopri45`
(``tests/test_ckernel.py`` checks the two agree). It serves the passive
experiment, where no Python controller sits in the loop.

It is built once with the system C compiler (``$CC``, ``cc`` or ``gcc``) into
the model cache and loaded with :mod:`ctypes`. :func:`build` says why it cannot
be had (:class:`CompilerMissing`: no compiler here; :class:`KernelBuildError`:
a compiler is there but the kernel did not compile or load, which is a bug);
:func:`load` returns None in either case and callers use the pure-Python
integrator.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from functools import cache
from pathlib import Path

import numpy as np

from .codegen import cache_dir
from .numeric import generated

__all__ = ["CompilerMissing", "KernelBuildError", "build", "integrate_constant_torque", "load"]


class CompilerMissing(RuntimeError):
    """No C compiler on this machine (``$CC``, ``cc``, ``gcc``): the kernel cannot be built."""


class KernelBuildError(RuntimeError):
    """A C compiler is there, but the kernel did not compile or does not load."""

_DP45 = r"""
#include <math.h>
/* Dormand & Prince (1980) tableau; step control and starting step as in
   Hairer, Norsett & Wanner, Solving ODEs I, II.4; dense output II.6. */
static const double c2=1.0/5, c3=3.0/10, c4=4.0/5, c5=8.0/9;
static const double a21=1.0/5, a31=3.0/40, a32=9.0/40, a41=44.0/45, a42=-56.0/15,
  a43=32.0/9, a51=19372.0/6561, a52=-25360.0/2187, a53=64448.0/6561, a54=-212.0/729,
  a61=9017.0/3168, a62=-355.0/33, a63=46732.0/5247, a64=49.0/176, a65=-5103.0/18656,
  b1=35.0/384, b3=500.0/1113, b4=125.0/192, b5=-2187.0/6784, b6=11.0/84;
static const double e1=71.0/57600, e3=-71.0/16695, e4=71.0/1920, e5=-17253.0/339200,
  e6=22.0/525, e7=-1.0/40;
static const double d1=-12715105075.0/11282082432, d3=87487479700.0/32700410799,
  d4=-10690763975.0/1880347072, d5=701980252875.0/199316789632,
  d6=-1453857185.0/822651844, d7=69997945.0/29380423;

static void f(const double *y, double u1, double u2, const double *p, double *dy) {
  double a[2]; accel(y[0], y[1], y[2], y[3], u1, u2, p, a);
  dy[0] = y[2]; dy[1] = y[3]; dy[2] = a[0]; dy[3] = a[1];
}

/* returns 0 ok, 1 diverged, 2 step underflow; stats = {steps, rejected, evals} */
int dp45(const double *p, double u1, double u2, const double *y0, double t0, double tf,
         const double *te, int nte, double *out, double rtol, double atol, double max_step,
         double limit, int *stats, double *t_end) {
  const int n = 4;
  double y[4], k1[4], k2[4], k3[4], k4[4], k5[4], k6[4], k7[4], ys[4], yn[4];
  int i, ko = 0, steps = 0, rej = 0, evals = 0, status = 0;
  for (i = 0; i < n; i++) y[i] = y0[i];
  f(y, u1, u2, p, k1); evals++;
  double d0 = 0, d1n = 0, d2 = 0, sc;
  for (i = 0; i < n; i++) { sc = atol + fabs(y[i]) * rtol; d0 += (y[i]/sc)*(y[i]/sc);
                            d1n += (k1[i]/sc)*(k1[i]/sc); }
  d0 = sqrt(d0 / n); d1n = sqrt(d1n / n);
  double h0 = (d0 < 1e-5 || d1n < 1e-5) ? 1e-6 : 0.01 * d0 / d1n;
  for (i = 0; i < n; i++) ys[i] = y[i] + h0 * k1[i];
  f(ys, u1, u2, p, k2); evals++;
  for (i = 0; i < n; i++) { sc = atol + fabs(y[i]) * rtol;
                            d2 += ((k2[i]-k1[i])/sc)*((k2[i]-k1[i])/sc); }
  d2 = sqrt(d2 / n) / h0;
  double mx = d1n > d2 ? d1n : d2;
  double h1 = mx <= 1e-15 ? fmax(1e-6, h0 * 1e-3) : pow(0.01 / mx, 0.2);
  double h = fmin(fmin(100 * h0, h1), fmin(max_step, tf - t0));
  while (ko < nte && te[ko] <= t0 + 1e-12) { for (i = 0; i < n; i++) out[4*ko+i] = y[i]; ko++; }
  double t = t0;
  while (t < tf - 1e-12 * fmax(1.0, fabs(tf))) {
    if (!(h >= 1e-12 * fmax(1.0, fabs(t)))) { status = 2; break; }  /* also a NaN step */
    if (h > tf - t) h = tf - t;
    for (i = 0; i < n; i++) ys[i] = y[i] + h*a21*k1[i];
    f(ys, u1, u2, p, k2);
    for (i = 0; i < n; i++) ys[i] = y[i] + h*(a31*k1[i] + a32*k2[i]);
    f(ys, u1, u2, p, k3);
    for (i = 0; i < n; i++) ys[i] = y[i] + h*(a41*k1[i] + a42*k2[i] + a43*k3[i]);
    f(ys, u1, u2, p, k4);
    for (i = 0; i < n; i++) ys[i] = y[i] + h*(a51*k1[i] + a52*k2[i] + a53*k3[i] + a54*k4[i]);
    f(ys, u1, u2, p, k5);
    for (i = 0; i < n; i++) ys[i] = y[i] + h*(a61*k1[i] + a62*k2[i] + a63*k3[i] + a64*k4[i]
                                              + a65*k5[i]);
    f(ys, u1, u2, p, k6);
    for (i = 0; i < n; i++) yn[i] = y[i] + h*(b1*k1[i] + b3*k3[i] + b4*k4[i] + b5*k5[i]
                                              + b6*k6[i]);
    f(yn, u1, u2, p, k7);
    evals += 6;
    double err = 0;
    for (i = 0; i < n; i++) {
      double ei = h*(e1*k1[i] + e3*k3[i] + e4*k4[i] + e5*k5[i] + e6*k6[i] + e7*k7[i]);
      double s = atol + rtol * fmax(fabs(y[i]), fabs(yn[i]));
      err += (ei/s)*(ei/s);
    }
    err = sqrt(err / n);
    if (!isfinite(err)) { h *= 0.25; rej++; continue; }
    if (err <= 1.0) {
      double tn = t + h;
      if (ko < nte && te[ko] <= tn + 1e-12) {
        double r2[4], r3[4], r4[4], r5[4];
        for (i = 0; i < n; i++) {
          r2[i] = yn[i] - y[i]; r3[i] = h*k1[i] - r2[i]; r4[i] = r2[i] - h*k7[i] - r3[i];
          r5[i] = h*(d1*k1[i] + d3*k3[i] + d4*k4[i] + d5*k5[i] + d6*k6[i] + d7*k7[i]);
        }
        while (ko < nte && te[ko] <= tn + 1e-12) {
          double th = (te[ko] - t) / h, th1 = 1.0 - th;
          for (i = 0; i < n; i++)
            out[4*ko+i] = y[i] + th*(r2[i] + th1*(r3[i] + th*(r4[i] + th1*r5[i])));
          ko++;
        }
      }
      t = tn;
      for (i = 0; i < n; i++) { y[i] = yn[i]; k1[i] = k7[i]; }
      steps++;
      double fac = err == 0 ? 10.0 : fmin(10.0, fmax(0.2, 0.9 * pow(err, -0.2)));
      h = fmin(h * fac, max_step);
      int bad = 0;
      for (i = 0; i < n; i++) if (!isfinite(y[i]) || fabs(y[i]) > limit) bad = 1;
      if (bad) { status = 1; break; }
    } else {
      rej++;
      h *= fmax(0.2, 0.9 * pow(err, -0.2));
    }
  }
  stats[0] = steps; stats[1] = rej; stats[2] = evals; stats[3] = ko;
  *t_end = t;
  return status;
}
"""


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def build_library(src: str, *, stem: str) -> ctypes.CDLL:
    """C source ``src`` compiled once into the model cache (named by its hash) and loaded.

    The library is built in a temporary folder and moved into place atomically, so
    parallel builds never see half a library.

    Raises
    ------
    CompilerMissing
        If no C compiler is found.
    KernelBuildError
        If the compiler fails (its first error line is in the message) or the built
        library does not load.
    """
    digest = hashlib.sha256(src.encode()).hexdigest()[:16]
    lib = cache_dir() / f"{stem}_{digest}.so"
    if not lib.is_file():
        cc = _compiler()
        if cc is None:
            raise CompilerMissing("no C compiler (set CC, or install cc/gcc): the compiled "
                                  "kernel is not built here")
        try:
            lib.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
                c_file = Path(tmp) / f"{stem}.c"
                c_file.write_text(src)
                so = Path(tmp) / f"{stem}.so"
                subprocess.run([cc, "-O2", "-shared", "-fPIC", "-o", str(so), str(c_file), "-lm"],
                               check=True, capture_output=True, text=True, timeout=60)
                os.replace(so, lib)  # atomic: parallel builds never see half a library
        except subprocess.CalledProcessError as exc:
            first = next((ln for ln in (exc.stderr or "").splitlines() if "error" in ln),
                         (exc.stderr or "").strip()[:200])
            raise KernelBuildError(f"{cc} failed on the kernel (exit {exc.returncode}): "
                                   f"{first}") from None
        except FileNotFoundError:
            raise CompilerMissing(f"the C compiler {cc!r} does not exist: the compiled kernel "
                                  "is not built here") from None
        except (OSError, subprocess.SubprocessError) as exc:
            raise KernelBuildError(f"building the kernel with {cc} failed: {exc}") from None
    try:
        return ctypes.CDLL(str(lib))
    except OSError as exc:
        raise KernelBuildError(f"the built kernel {lib} does not load: {exc}") from None


@cache
def build() -> ctypes.CDLL:
    """The compiled kernel, building it into the model cache on first use.

    Returns
    -------
    ctypes.CDLL
        The library, with ``dp45``'s argument and result types set.

    Raises
    ------
    CompilerMissing
        If no C compiler is found.
    KernelBuildError
        If the compiler fails on the kernel (its first error line is in the
        message) or the built library does not load.
    """
    dll = build_library(generated().C_ACCEL + _DP45, stem="rrbot_dp45")
    dp = ctypes.POINTER(ctypes.c_double)
    dll.dp45.argtypes = [dp, ctypes.c_double, ctypes.c_double, dp, ctypes.c_double,
                         ctypes.c_double, dp, ctypes.c_int, dp, ctypes.c_double, ctypes.c_double,
                         ctypes.c_double, ctypes.c_double, ctypes.POINTER(ctypes.c_int), dp]
    dll.dp45.restype = ctypes.c_int
    return dll


@cache
def load() -> ctypes.CDLL | None:
    """The compiled kernel (see :func:`build`), or None when it cannot be had here.

    No compiler is an expected situation (silent); a compiler that fails on the
    kernel is a bug, said once as a warning before falling back.
    """
    try:
        return build()
    except CompilerMissing:
        return None
    except KernelBuildError as exc:
        warnings.warn(f"compiled kernel unavailable, using the Python integrator: {exc}",
                      RuntimeWarning, stacklevel=2)
        return None


def integrate_constant_torque(params_vec: tuple[float, ...], u: tuple[float, float], x0,
                              t_eval: np.ndarray, *, rtol: float, atol: float, max_step: float,
                              limit: float) -> tuple[np.ndarray, np.ndarray, str, dict] | None:
    """Integrate ẋ = f(x, u) with u constant; None when the kernel is not available.

    Returns (t (K,), X (K, 4), status, stats) with K ≤ len(t_eval) (fewer if it diverged).
    """
    dll = load()
    if dll is None:
        return None
    dp = ctypes.POINTER(ctypes.c_double)
    p = np.ascontiguousarray(params_vec, dtype=float)
    y0 = np.ascontiguousarray(x0, dtype=float)
    te = np.ascontiguousarray(t_eval, dtype=float)
    out = np.zeros((te.size, 4))
    stats = (ctypes.c_int * 4)()
    t_end = ctypes.c_double()
    code = dll.dp45(p.ctypes.data_as(dp), float(u[0]), float(u[1]), y0.ctypes.data_as(dp),
                    float(te[0]), float(te[-1]), te.ctypes.data_as(dp), te.size,
                    out.ctypes.data_as(dp), rtol, atol, min(max_step, 1e300), limit, stats,
                    ctypes.byref(t_end))
    k = stats[3]
    status = {0: "ok", 1: f"diverged at t={t_end.value:.3f} s (|state| > {limit:g})",
              2: f"step size underflow at t={t_end.value:.4g} s"}[code]
    return te[:k], out[:k], status, {"n_steps": stats[0], "n_rejected": stats[1],
                                      "n_evals": stats[2]}
