"""``rrbot run``'s figure worker draws the same figures as the run's own process.

Source of truth: :func:`rrbot_lab.report.artifacts.draw_run_figures` in this
process; the forked worker (report/figure_worker.py) must give the same PNG pixels,
and fall back to drawing here when it cannot take a run.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PIL import Image

from rrbot_lab.experiments.registry import get
from rrbot_lab.experiments.runner import run_experiment
from rrbot_lab.report import figures_layout
from rrbot_lab.report.artifacts import draw_run_figures, write_run
from rrbot_lab.report.figure_worker import FigureWorker


@pytest.fixture(scope="module")
def outcome():
    return run_experiment(get("a2-lqr"), backend="model", duration=3.0)


def _pixels(path):
    return np.asarray(Image.open(path).convert("RGB"))


def test_the_worker_draws_the_same_pixels_as_this_process(outcome, tmp_path):
    figures_layout.forget()  # both start from the same (empty) layout store
    worker = FigureWorker.start()
    assert worker is not None  # Linux has fork
    here = draw_run_figures(outcome, tmp_path / "here")
    figures_layout.forget()
    there = worker.draw(outcome, tmp_path / "there")
    assert there is not None
    assert [p.name for p in there] == [p.name for p in here] == \
        ["model-states.png", "model-inputs.png", "model-eigenvalues.png"]
    for a, b in zip(here, there):
        assert np.array_equal(_pixels(a), _pixels(b)), a.name


def test_a_run_the_worker_cannot_take_is_drawn_here(outcome, tmp_path, capsys):
    # a design holding a lambda does not pickle: the parent draws, with a note
    odd = dataclasses.replace(outcome, design={**outcome.design, "f": lambda x: x},
                              report={**outcome.report, "artifacts": []})
    worker = FigureWorker.start()
    paths = write_run(odd, tmp_path, worker=worker)
    names = sorted(p.name for p in paths)
    assert names == ["model-eigenvalues.png", "model-inputs.png", "model-states.png",
                     "model.csv", "model.json"]
    assert "figures drawn here instead" in capsys.readouterr().err
