"""``rrbot view``: the RRBot live in a browser page (light to import: heavy modules load in run()).

* ``rrbot view --run EXPERIMENT [--backend …] [design options]`` runs an experiment
  here and plays it at real time (``--speed X``); the tuning panel re-runs it;
* ``rrbot view --ros`` shows a running ``rrbot ros`` (or Gazebo) live, with its
  pause/unpause/reset/set-configuration services on buttons;
* ``rrbot view RESULT_DIR`` replays what ``rrbot run``/``rrbot lab`` wrote.

The page's address is the first line on stderr. It binds 127.0.0.1 unless
``--host`` says otherwise; ``--port 0`` (the default) takes a free port.
"""

from __future__ import annotations

import argparse
import sys

from ..argtypes import number

__all__ = ["add_arguments", "run"]


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = -1
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"--port must be a whole number 0-65535 (0: a free "
                                         f"port), got {text!r}")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``rrbot view``, with every experiment's design options as ``rrbot run``."""
    from ..cli import _design_flags
    parser.description = ("Show the RRBot in 3D with live joint-angle, velocity and torque plots "
                          "in a local web page. The page's address is the first line on stderr.")
    parser.add_argument("source", nargs="?", default=None, metavar="RESULT_DIR",
                        help="replay a finished run: a folder rrbot run/lab wrote, or a "
                             "<backend>.json in it")
    parser.add_argument("--run", default=None, metavar="EXPERIMENT",
                        help="run this experiment here and play it (e.g. a2-lqr)")
    parser.add_argument("--ros", action="store_true",
                        help="show a running `rrbot ros` (or Gazebo's RRBot) live")
    parser.add_argument("--experiment", default=None, metavar="EXPERIMENT",
                        help="with --ros: draw this experiment's spec bands and reference "
                             "ghost (e.g. a4-fl while your script runs it)")
    parser.add_argument("--port", type=_port, default=0,
                        help="TCP port (default 0: a free one)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to bind (default 127.0.0.1; 0.0.0.0 exposes the page to "
                             "your network: do it deliberately)")
    parser.add_argument("--speed", type=number("--speed"), default=1.0, metavar="X",
                        help="playback speed, × real time (default 1)")
    parser.add_argument("--backend", default="model", help="model, physics or ros (--run)")
    parser.add_argument("--params", default=None, help="design model: course or gazebo")
    parser.add_argument("--timing", choices=("continuous", "sampled"), default=None,
                        help="as rrbot run")
    parser.add_argument("--rate", type=number("--rate (Hz)"), default=None, help="as rrbot run")
    parser.add_argument("--delay", type=number("--delay (s)", strict=False), default=None,
                        help="as rrbot run")
    parser.add_argument("--x0", default=None, metavar="T1,T2,DT1,DT2",
                        help="start state in degrees and deg/s")
    parser.add_argument("--set", default=None, metavar="NAME=VALUE,…",
                        help="robot variation (as rrbot run)")
    parser.add_argument("--robot", default=None, metavar="FILE.toml",
                        help="robot variation from a test-robot file")
    parser.add_argument("--duration", type=number("--duration (s)"), default=None,
                        help="override the run length, s")
    parser.add_argument("--controller", default=None, metavar="FILE.py[:Class]",
                        help="your controller instead of the experiment's")
    parser.add_argument("--saturate", action="store_true", help="clip torques to the bounds")
    parser.add_argument("--noise", type=number("--noise", strict=False), default=None,
                        help="sensor noise std on sampled runs, rad")
    parser.add_argument("--seed", type=int, default=0, help="noise seed")
    parser.add_argument("--debug", action="store_true", help="print tracebacks of failed runs")
    parser.add_argument("--verbose", action="store_true", help="log every HTTP request")
    for name, help_ in _design_flags().items():  # the same flags, dests and help as rrbot run
        parser.add_argument(f"--{name}", dest=f"opt_{name}", default=None, help=help_,
                            metavar="VALUES")


def run(args: argparse.Namespace) -> int:
    """``rrbot view``: serve the page until interrupted (Ctrl-C or SIGTERM); exit status."""
    import signal
    import threading

    from ..errors import OptionError

    chosen = [n for n, v in (("RESULT_DIR", args.source), ("--run", args.run),
                             ("--ros", args.ros)) if v]
    if len(chosen) != 1:
        raise OptionError("give one of --run EXPERIMENT, --ros or RESULT_DIR"
                          + (f" (got {' and '.join(chosen)})" if chosen else ""))
    from ..cli import _design_flags

    texts = {n: getattr(args, f"opt_{n}") for n in _design_flags()
             if getattr(args, f"opt_{n}", None) is not None}
    args.design_text = texts
    if texts and not args.run:
        raise OptionError(f"design options ({', '.join('--' + k for k in texts)}) go with "
                          "--run EXPERIMENT")
    if args.experiment and not args.ros:
        raise OptionError("--experiment goes with --ros (with --run the experiment is given)")
    job = None
    if args.run:
        from .sources import RunApp

        app = RunApp(args, args.run)
        job = app.prepare(args.run, args.backend, texts)
    elif args.ros:
        from .ros_source import RosApp

        app = RosApp(experiment=args.experiment)
    else:
        from .sources import ReplayApp

        app = ReplayApp(args, args.source)
    from .server import ViewServer

    try:
        server = ViewServer(app, host=args.host, port=args.port, verbose=args.verbose)
    except OSError as exc:
        raise OptionError(f"cannot listen on {args.host}:{args.port} ({exc.strerror or exc}); "
                          "choose another --port (0 picks a free one)") from None
    print(f"rrbot view: {server.url}", file=sys.stderr, flush=True)
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"rrbot view: note: listening on {args.host}: whoever reaches this machine can "
              "open the page and start runs", file=sys.stderr, flush=True)
    what = {"run": f"playing {args.run} on {args.backend}", "ros": "showing ROS live",
            "replay": f"replaying {args.source}"}[app.mode]
    print(f"rrbot view: {what}; Ctrl-C stops", file=sys.stderr, flush=True)
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    server.start()
    if job is not None:
        app.start(job)
    try:
        done.wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
        if hasattr(app, "close"):
            app.close()
    return 0
