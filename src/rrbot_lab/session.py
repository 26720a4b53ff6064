"""Warm, in-process runs for notebooks and the live view: import once, design once, run often.

A :class:`Session` keeps everything a run needs loaded in the process (the
runner, the design modules, the generated model, SciPy's solvers), and the
designs are remembered for equal inputs (:mod:`.experiments.designs`), so a
second run of an experiment costs its simulation plus a few milliseconds.
Nothing that depends on an option is reused when that option changes: a new
``Q`` is a new design, and every run simulates afresh. Each run returns the
same :class:`~rrbot_lab.experiments.runner.RunOutcome` as ``rrbot run``
(``outcome.report`` is its JSON object, ``outcome.result`` the trajectory).

Design options are keywords, as typed on the command line (``Q="10,10,1,1"``,
parsed by the experiment's own option) or already parsed (arrays, tuples);
``observer_poles`` stands for ``--observer-poles``. Every other keyword is
:func:`~rrbot_lab.experiments.runner.run_experiment`'s (``backend``,
``duration``, ``x0``, ``robot``, ``timing``, ``noise_std``, ``controller`` …).

Examples
--------
>>> from rrbot_lab.session import Session
>>> lab = Session()
>>> first = lab.run("a2-lqr", duration=2.0)
>>> again = lab.run("a2-lqr", duration=2.0)      # designed once, simulated again
>>> bool((first.result.x == again.result.x).all()), first.report["passed"]
(True, False)
>>> tuned = lab.run("a2-lqr", Q="10,10,1,1", duration=2.0)   # a changed option: a new design
>>> tuned.report["design"]["Q"][0][0], tuned.report["design"]["K"] != first.report["design"]["K"]
(10.0, True)

(2 s is too short to converge: ``passed`` is False; the full 15 s run passes.)
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import DesignError

if TYPE_CHECKING:
    from .experiments.base import Experiment
    from .experiments.runner import RunOutcome

__all__ = ["Session", "run"]


class Session:
    """Experiments run in this process, warm after the first run (see the module notes).

    Parameters
    ----------
    backend : {"model", "physics", "ros"}, keyword-only
        Default backend of :meth:`run` (default ``model``).
    params : str or RobotParams, keyword-only, optional
        Default design model (as ``rrbot run --params``).
    out : str or Path, keyword-only
        Where :meth:`save` writes (``OUT/EXPERIMENT/``), default ``rrbot-out``.

    Attributes
    ----------
    last : RunOutcome or None
        The most recent run.
    """

    def __init__(self, *, backend: str = "model", params=None,
                 out: str | Path = "rrbot-out") -> None:
        self.backend = backend
        self.params = params
        self.out = Path(out)
        self.last: RunOutcome | None = None

    @staticmethod
    def experiment(exp_id: str | Experiment) -> Experiment:
        """The experiment called ``exp_id`` (a one-line error lists the valid ids)."""
        from .experiments.base import Experiment
        from .experiments.registry import get

        return exp_id if isinstance(exp_id, Experiment) else get(exp_id)

    def options(self, exp_id: str | Experiment, **given: Any) -> dict:
        """Design options from keywords: text parsed as ``rrbot run`` parses it, values kept."""
        exp = self.experiment(exp_id)
        accepted = {o.name: o for o in exp.options}
        out = {}
        for key, value in given.items():
            name = key if key in accepted else key.replace("_", "-")
            if name not in accepted:
                valid = ", ".join(accepted) or "none"
                raise DesignError(f"{exp.id} does not take {key!r}; its design options: {valid};"
                                  f" run settings: {', '.join(sorted(_run_keywords()))}")
            out[name] = accepted[name].parse(value) if isinstance(value, str) else value
        return out

    def run(self, experiment: str | Experiment, /, *, options: dict | None = None,
            **kwargs: Any) -> RunOutcome:
        """Design (remembered), run and judge one experiment.

        Parameters
        ----------
        experiment : str or Experiment
            ``a2-lqr`` …
        options : dict, optional
            Design options already parsed (as ``run_experiment`` takes them).
        **kwargs
            Design options by name (``Q="10,10,1,1"``, ``observer_poles=…``) and
            any keyword of :func:`~rrbot_lab.experiments.runner.run_experiment`.

        Returns
        -------
        RunOutcome
            As ``rrbot run`` makes it (no files written: see :meth:`save`).
        """
        from .experiments.runner import run_experiment

        exp = self.experiment(experiment)
        run_kw = _run_keywords()
        design_kw = {k: v for k, v in kwargs.items() if k not in run_kw}
        opts = {**(options or {}), **self.options(exp, **design_kw)}
        settings = {"backend": self.backend, "params": self.params,
                    **{k: v for k, v in kwargs.items() if k in run_kw}}
        self.last = run_experiment(exp, options=opts, **settings)
        return self.last

    def warm(self, *experiments: str) -> Session:
        """Load what the first run of ``experiments`` (default: all) would load, and design them.

        Returns the session, so ``lab = Session().warm("a2-lqr")`` reads naturally.
        """
        from .experiments import designs
        from .experiments.base import resolve
        from .experiments.registry import all_experiments
        from .experiments.runner import run_experiment
        from .params import get_params

        exps = [self.experiment(e) for e in experiments] or all_experiments()
        for exp in exps:
            for fn in (exp.build, exp.reference, exp.extra_checks, exp.extra_metrics):
                resolve(fn)
            designs.design(exp, get_params(self.params or "course"), {})
        # one very short run loads the simulation, metric and model code
        run_experiment(exps[0], backend=self.backend, params=self.params, duration=0.05)
        return self

    def figures(self, outcome: RunOutcome | None = None) -> dict:
        """The run's figures (name -> matplotlib Figure), as ``rrbot run`` draws them."""
        outcome = outcome or self._last()
        from .report.figures import figures_for

        return figures_for(outcome.experiment.id, {outcome.report["backend"]: outcome})

    def save(self, outcome: RunOutcome | None = None, *, figures: bool = True) -> list[Path]:
        """Write the run's CSV, JSON and figures to ``OUT/EXPERIMENT/`` (as ``rrbot run``)."""
        outcome = outcome or self._last()
        from .report.artifacts import write_run

        return write_run(outcome, self.out / outcome.experiment.id, figures=figures)

    def _last(self) -> RunOutcome:
        if self.last is None:
            raise DesignError("no run yet: call Session.run(EXPERIMENT) first")
        return self.last


def _run_keywords() -> set[str]:
    """run_experiment's settings (every keyword but the experiment and its options)."""
    import inspect

    from .experiments.runner import run_experiment

    return set(inspect.signature(run_experiment).parameters) - {"exp_id", "options"}


_DEFAULT: Session | None = None


def run(experiment: str, /, **kwargs: Any) -> RunOutcome:
    """:meth:`Session.run` on one process-wide session (``rrbot_lab.session.run("a2-lqr")``)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = Session()
    return _DEFAULT.run(experiment, **kwargs)
