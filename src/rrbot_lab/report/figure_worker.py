"""Draw one run's figures in a child process that got matplotlib ready in the meantime.

Importing matplotlib and the figure code costs about as much as designing and
simulating a whole a2 run (0.4–0.5 s each on this project's machines). ``rrbot run``
therefore forks a :class:`FigureWorker` before it imports anything heavy: the child
imports the figure code on the second core while the parent designs and simulates,
then draws the figures of the finished run it is sent. The figures are the same as
:func:`rrbot_lab.report.artifacts.write_run` draws in-process (the same functions
draw them); when the worker cannot be had (no ``fork``, a run that does not pickle,
the child failed) the parent draws them itself.

Examples
--------
>>> from rrbot_lab.report.figure_worker import FigureWorker
>>> worker = FigureWorker.start()  # doctest: +SKIP
>>> paths = worker.draw(outcome, "rrbot-out/a2-lqr")  # doctest: +SKIP
"""

from __future__ import annotations

import multiprocessing
import pickle
import sys
from pathlib import Path

__all__ = ["FigureWorker"]


def _serve(conn) -> None:
    """The child: import the figure code, then draw what the parent sends (once)."""
    try:
        from . import figures  # the heavy part: matplotlib and the figure modules
        from .artifacts import draw_run_figures

        figures.prepare()
    except Exception as exc:  # noqa: BLE001 - told to the parent, which draws itself
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    try:
        job = conn.recv()
    except EOFError:  # the parent went away (or needs no figures)
        return
    try:
        from ..experiments.registry import get
        from ..experiments.runner import RunOutcome

        exp_id, result, design, report, folder = pickle.loads(job)
        outcome = RunOutcome(experiment=get(exp_id), result=result, design=design,
                             report=report)
        paths = draw_run_figures(outcome, Path(folder))
        conn.send(("ok", [str(p) for p in paths]))
    except Exception as exc:  # noqa: BLE001 - told to the parent, which draws itself
        conn.send(("error", f"{type(exc).__name__}: {exc}"))


class FigureWorker:
    """A forked child that draws one run's figures (see the module docstring)."""

    def __init__(self, proc, conn) -> None:
        self._proc, self._conn = proc, conn

    @classmethod
    def start(cls) -> FigureWorker | None:
        """Fork the worker now (before heavy imports); None where ``fork`` is unavailable."""
        if "fork" not in multiprocessing.get_all_start_methods():
            return None
        ctx = multiprocessing.get_context("fork")
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_serve, args=(child,), daemon=True, name="rrbot-figures")
        try:
            proc.start()
        except OSError:
            return None
        child.close()
        return cls(proc, parent)

    def draw(self, outcome, folder: str | Path) -> list[Path] | None:
        """The figures of ``outcome`` written into ``folder``; None if the worker could not.

        Parameters
        ----------
        outcome : rrbot_lab.experiments.runner.RunOutcome
            A finished run.
        folder : str or Path
            The run's folder (as :func:`~rrbot_lab.report.artifacts.write_run`'s).
        """
        try:
            job = pickle.dumps((outcome.experiment.id, outcome.result, outcome.design,
                                outcome.report, str(folder)))
            self._conn.send(job)
            status, value = self._conn.recv()
        except (OSError, EOFError, pickle.PicklingError, TypeError, AttributeError):
            status, value = "error", "the figure worker could not take this run"
        finally:
            self.close()
        if status == "ok":
            return [Path(p) for p in value]
        if value:
            print(f"rrbot: figures drawn here instead ({value})", file=sys.stderr)
        return None

    def close(self) -> None:
        """Stop the worker (idempotent)."""
        try:
            self._conn.close()
        except OSError:
            pass
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(timeout=5)
