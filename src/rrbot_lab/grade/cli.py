"""``rrbot grade``: the command line (``add_arguments`` and ``run``, wired by ``rrbot_lab.cli``).

::

    rrbot grade ASSIGNMENT SUBMISSION… --out DIR [--robots FILE] [--scheduler tcp://HOST:PORT]
                [--jobs N] [--force] [--json] …
    rrbot grade ASSIGNMENT --gradescope-bundle DIR [--robots FILE]

``ASSIGNMENT`` is ``a2`` … ``a6`` or one experiment id (``a2-lqr``); each
SUBMISSION a workspace folder from ``rrbot init`` or one ``.py`` file. Writes
``DIR/<submission>/results.json`` (Gradescope's format), ``DIR/<submission>/index.html``,
``DIR/scores.csv`` and ``DIR/index.html``; a rerun skips submissions whose
complete results match their inputs. Exit status 0 when every submission was
graded (whatever the students scored), 1 when one could not be, 2 for bad
input (one line, no traceback). Also runnable as ``python -m rrbot_lab.grade``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..argtypes import number, whole

__all__ = ["add_arguments", "main", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``rrbot grade`` arguments to ``parser`` (the CLI calls this)."""
    parser.add_argument("assignment", nargs="?", metavar="ASSIGNMENT",
                        help="a2 … a6, or one experiment id (e.g. a2-lqr)")
    parser.add_argument("submissions", nargs="*", metavar="SUBMISSION",
                        help="workspace folders (from `rrbot init`) or .py controller files")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="output folder: DIR/<submission>/results.json and index.html, "
                             "DIR/scores.csv, DIR/index.html")
    parser.add_argument("--robots", metavar="FILE.toml", default=None,
                        help="test robots ([[case]] tables; default: the assignment's own, "
                             "grade/robots/aN.toml)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None,
                        help="grade on a running Dask cluster (its workers need this rrbot-lab "
                             "and the same file system)")
    parser.add_argument("--jobs", type=whole("--jobs"), default=None, metavar="N",
                        help="local worker processes (default: one per CPU; 1: serial)")
    parser.add_argument("--force", action="store_true",
                        help="regrade submissions whose results are complete and unchanged")
    parser.add_argument("--duration", type=number("--duration"), default=None, metavar="S",
                        help="shorten every run to S seconds (to try the grader; the spec "
                             "then cannot be met)")
    parser.add_argument("--call-timeout", type=number("--call-timeout"), default=2.0,
                        metavar="S", help="seconds a controller may take to answer one call "
                                          "(default 2); longer is a hang")
    parser.add_argument("--memory-mb", type=whole("--memory-mb"), default=1024, metavar="MB",
                        help="address space of a submission's process (default 1024)")
    parser.add_argument("--batch-students", action="store_true",
                        help="run a student's controller on all test robots at once: one "
                             "instance per robot in one sandboxed child, one request per "
                             "sample (same grades unless its instances share state)")
    parser.add_argument("--no-figures", action="store_true",
                        help="no figures in the feedback pages (faster)")
    parser.add_argument("--results-json", metavar="FILE", default=None,
                        help="also write the (one) submission's results.json here "
                             "(Gradescope: /autograder/results/results.json)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object: the submissions' scores")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--gradescope-bundle", metavar="DIR", default=None,
                        help="write a Gradescope autograder (setup.sh, run_autograder, the test "
                             "robots, rrbot-lab's source, autograder.zip) to DIR and exit")


def run(args: argparse.Namespace) -> int:
    """Run ``rrbot grade`` with parsed ``args``; the exit status (see the module notes).

    Raises
    ------
    rrbot_lab.errors.RRBotError
        For bad input (the CLI prints it as one line, exit status 2).
    """
    from ..errors import OptionError
    from ..sim.result import atomic_write_text
    from .cases import GradeSettings
    from .grader import GradeOptions, grade
    from .remote import HostLimits

    if not args.assignment:
        raise OptionError("rrbot grade needs an ASSIGNMENT (a2 … a6 or an experiment id)")
    if args.gradescope_bundle:
        if args.submissions or args.out:
            raise OptionError("--gradescope-bundle writes the autograder only: drop the "
                              "submissions and --out")
        from .bundle import write_bundle

        paths = write_bundle(args.gradescope_bundle, label=args.assignment, robots=args.robots)
        for p in paths:
            print(p)
        return 0
    if not args.submissions:
        raise OptionError("rrbot grade needs at least one SUBMISSION (a workspace folder or a "
                          ".py file)")
    if not args.out:
        raise OptionError("rrbot grade needs --out DIR (where the results go)")
    if args.results_json and len(args.submissions) != 1:
        raise OptionError("--results-json takes the results of one submission; give one")
    settings = GradeSettings(duration=args.duration, batch_students=args.batch_students)
    options = GradeOptions(settings=settings,
                           limits=HostLimits(call_s=args.call_timeout,
                                             memory_mb=args.memory_mb),
                           figures=not args.no_figures)
    rows = grade(args.assignment, args.submissions, out=args.out, robots=args.robots,
                 scheduler=args.scheduler, jobs=args.jobs, force=args.force, options=options,
                 progress=not args.quiet and not args.json)
    if args.results_json:
        atomic_write_text(args.results_json, json.dumps(rows[0]["results"], indent=1) + "\n")
    failed = [r for r in rows if r["status"] != "graded"]
    if args.json:
        print(json.dumps({"assignment": args.assignment, "out": str(Path(args.out)),
                          "submissions": [{k: r.get(k) for k in ("name", "status", "score",
                                                                  "max_score", "resumed")}
                                          for r in rows]}))
    else:
        for r in rows:
            note = " (unchanged, not regraded)" if r.get("resumed") else ""
            why = f": {r['note']}" if r.get("note") else ""
            print(f"{r['name']}: {r['score']:g} / {r['max_score']:g} {r['status']}{note}{why}")
        print(f"class summary: {Path(args.out) / 'index.html'}", file=sys.stderr)
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    """``python -m rrbot_lab.grade …``: the same as ``rrbot grade …``."""
    import os

    from ..errors import RRBotError

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    parser = argparse.ArgumentParser(prog="rrbot grade",
                                     description="grade submissions on test robots")
    add_arguments(parser)
    try:
        return run(parser.parse_args(argv))
    except RRBotError as exc:
        print(f"rrbot grade: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rrbot grade: interrupted", file=sys.stderr)
        return 130
