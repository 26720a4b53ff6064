"""Benchmark of the grader (issue 12): the cost of the sandbox per submission and per case.

For the reference controllers of a3, a4 and a6 (``kits/solutions``), on the
default test robots of their assignment, in the same run:

* **in process**: ``run_experiment(..., controller="FILE.py:Class")``, the
  student's class imported here (what ``rrbot run --controller`` does);
* **sandboxed**: the same class built in a sandboxed child
  (:class:`rrbot_lab.grade.remote.ControllerHost`) and sampled over pipes by
  :class:`~rrbot_lab.grade.remote.RemoteController`, a fresh instance per case,
  as ``rrbot grade`` runs it; the reports must be equal (same passed,
  t_converge, peak torques);
* **child start**: starting a submission's child and building its first
  controller (interpreter, NumPy, rrbot-lab, the student's module), then
  closing it: the fixed sandbox cost per submission;
* **grade()**: whole submissions through :func:`rrbot_lab.grade.grader.grade`
  (serially, feedback figures included): submissions × cases per minute;
* **batched**: the same a4 and a6 submissions graded case by case and with
  ``--batch-students`` (every robot of a phase at once, one instance per robot in
  one child, one request per sample), in the same run; the tests must be equal;
  and a2 (its gain target's cases are batched by default) with batching off and on.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_grade.py [--starts 5]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import rrbot_lab  # noqa: E402
from rrbot_lab.experiments.runner import run_experiment  # noqa: E402
from rrbot_lab.grade.cases import case_seed  # noqa: E402
from rrbot_lab.grade.grader import GradeOptions, grade  # noqa: E402
from rrbot_lab.grade.remote import ControllerHost  # noqa: E402
from rrbot_lab.grade.robots import default_robots  # noqa: E402
from rrbot_lab.model.codegen import cache_dir  # noqa: E402
from rrbot_lab.params import get_params  # noqa: E402
from rrbot_lab.sim.variation import load_cases  # noqa: E402

SOL = Path(rrbot_lab.__file__).resolve().parent / "kits" / "solutions"
WORK = (("a3", "a3-observer", "a3.py", "ObserverController", "course"),
        ("a4", "a4-fl", "a4.py", "FeedbackLinearization", "gazebo"),
        ("a6", "a6-adaptive", "a6.py", "AdaptiveController", "course"))


def _key(rep: dict) -> tuple:
    return (rep["passed"], rep["t_converge_s"], tuple(round(v, 9) for v in rep["max_abs_tau"]))


def per_case(assignment, exp, module, cls, params) -> None:
    cases = load_cases(default_robots(assignment))
    design = get_params(params)
    spec = f"{SOL / module}:{cls}"
    t0 = time.perf_counter()
    local = [run_experiment(exp, backend="physics", params=design, controller=spec, robot=c,
                            seed=case_seed(exp, c.name)).report for c in cases]
    t_local = (time.perf_counter() - t0) / len(cases)
    with ControllerHost({module: SOL / module}, preload=[module], python_path=[cache_dir()],
                        env={"RRBOT_CACHE_DIR": str(cache_dir())}) as host:
        host.new(f"{module}:{cls}", params=design.as_dict())  # warm (imports), not timed
        t0 = time.perf_counter()
        remote, calls = [], 0
        for c in cases:
            ctrl = host.new(f"{module}:{cls}", params=design.as_dict())
            remote.append(run_experiment(exp, backend="physics", params=design,
                                         controller=ctrl, robot=c,
                                         seed=case_seed(exp, c.name)).report)
            calls += ctrl.calls
        t_remote = (time.perf_counter() - t0) / len(cases)
    same = [_key(a) for a in local] == [_key(b) for b in remote]
    print(f"{exp:12s} {len(cases)} cases: in process {t_local * 1e3:6.0f} ms/case, sandboxed "
          f"{t_remote * 1e3:6.0f} ms/case ({calls / len(cases):.0f} calls, "
          f"{(t_remote - t_local) / max(calls / len(cases), 1) * 1e6:.0f} µs/call over in "
          f"process); reports equal: {same}")


def starts(n: int) -> None:
    for _, _, module, cls, params in WORK:
        design = get_params(params).as_dict()
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            host = ControllerHost({module: SOL / module}, preload=[module],
                                  python_path=[cache_dir()],
                                  env={"RRBOT_CACHE_DIR": str(cache_dir())})  # as grade does
            host.new(f"{module}:{cls}", params=design)
            host.close()
            times.append(time.perf_counter() - t0)
        print(f"child start + first {cls} + close ({module}): median "
              f"{statistics.median(times) * 1e3:.0f} ms of {n} (min {min(times) * 1e3:.0f})")


def whole(n_subs: int) -> None:
    tmp = Path(tempfile.mkdtemp(prefix="bench-grade-"))
    try:
        subs = []
        for i in range(n_subs):
            p = tmp / f"student{i}.py"
            shutil.copy(SOL / "a4.py", p)
            subs.append(p)
        n_cases = len(load_cases(default_robots("a4")))
        for figures in (False, True):
            t0 = time.perf_counter()
            grade("a4", subs, out=tmp / f"out{figures}", jobs=1, progress=False, force=True,
                  options=GradeOptions(figures=figures))
            dt = time.perf_counter() - t0
            print(f"grade a4, {n_subs} submissions x {n_cases} cases, serial, figures "
                  f"{'on' if figures else 'off'}: {dt:.1f} s = {dt / n_subs:.2f} s/submission "
                  f"= {60 * n_subs * n_cases / dt:.0f} submission-cases per minute")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def batched(n_subs: int) -> None:
    from rrbot_lab.grade.cases import GradeSettings

    tmp = Path(tempfile.mkdtemp(prefix="bench-grade-batch-"))
    try:
        for assignment, module, key in (("a4", "a4.py", "batch_students"),
                                        ("a6", "a6.py", "batch_students"),
                                        ("a2", "a2.py", "batch")):
            subs = []
            for i in range(n_subs):
                if assignment == "a2":  # a workspace: its gain targets (K from its design)
                    from rrbot_lab.kits.workspace import fill_solution, init_workspace

                    p = tmp / f"{assignment}_student{i}"
                    init_workspace(assignment, p)
                    fill_solution(assignment, p, force=True)
                else:
                    p = tmp / f"{assignment}_student{i}.py"
                    shutil.copy(SOL / module, p)
                subs.append(p)
            n_cases = len(load_cases(default_robots(assignment)))
            times, tests = {}, {}
            grade(assignment, subs[:1], out=tmp / f"{assignment}warm", jobs=1, progress=False,
                  force=True, options=GradeOptions(figures=False))  # imports, caches: untimed
            for on in (False, True):
                settings = GradeSettings(**{key: on}) if key == "batch_students" else \
                    GradeSettings(batch=on)
                t0 = time.perf_counter()
                rows = grade(assignment, subs, out=tmp / f"{assignment}{on}", jobs=1,
                             progress=False, force=True,
                             options=GradeOptions(figures=False, settings=settings))
                times[on] = time.perf_counter() - t0
                tests[on] = [[{k: t[k] for k in ("name", "status", "score", "output")}
                              for t in r["results"]["tests"]] for r in rows]
            print(f"grade {assignment}, {n_subs} x {n_cases} cases, {key}: off "
                  f"{times[False]:.1f} s, on {times[True]:.1f} s, ratio "
                  f"{times[False] / times[True]:.2f}x; tests equal: {tests[False] == tests[True]}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=5, help="child starts to time per module")
    ap.add_argument("--submissions", type=int, default=4, help="submissions for grade()")
    ap.add_argument("--only-batched", action="store_true", help="only the batched comparison")
    args = ap.parse_args()
    if args.only_batched:
        batched(max(1, args.submissions // 2))
        return
    print(f"{os.cpu_count()} CPUs; physics robot, default test robots per assignment")
    for w in WORK:
        per_case(*w)
    starts(args.starts)
    whole(args.submissions)
    batched(max(1, args.submissions // 2))


if __name__ == "__main__":
    main()
