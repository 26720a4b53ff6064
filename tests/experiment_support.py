"""Shared by the experiment tests: run a grid of experiments × backends once per module."""

from __future__ import annotations

import time


def run_grid(exp_ids, backends):
    """Run each experiment on each backend with its defaults.

    Returns ({(exp_id, backend): RunOutcome}, {(exp_id, backend): wall seconds}).
    """
    from rrbot_lab.experiments.runner import run_experiment

    out, wall = {}, {}
    for e in exp_ids:
        for b in backends:
            t0 = time.perf_counter()
            out[e, b] = run_experiment(e, backend=b)
            wall[e, b] = time.perf_counter() - t0
    return out, wall
