"""The warm in-process mode (issue 15, item 5): rrbot_lab.session and remembered designs.

A remembered design must be indistinguishable from a fresh one: the reference for
every comparison here is the same run made right after ``designs.clear()`` (a
second, independent path through ``build``), compared exactly. Speed is measured in
benchmarks/bench_cli.py, not here.
"""

from __future__ import annotations

import doctest

import numpy as np
import pytest

from rrbot_lab import session as session_mod
from rrbot_lab.errors import DesignError
from rrbot_lab.experiments import base as base_mod
from rrbot_lab.experiments import designs
from rrbot_lab.experiments.registry import get
from rrbot_lab.experiments.runner import run_experiment
from rrbot_lab.session import Session


@pytest.mark.parametrize("module", [session_mod, designs, base_mod])
def test_docstring_examples_run(module):
    res = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert res.attempted > 0 and res.failed == 0


@pytest.mark.parametrize(("exp_id", "backend"), [("a6-adaptive", "model"),  # α̂ is state
                                                 ("a3-observer", "physics")])  # x̂ and ZOH cache
def test_a_remembered_design_runs_exactly_as_a_fresh_one(exp_id, backend):
    designs.clear()
    fresh = run_experiment(exp_id, backend=backend, duration=1.5)
    for _ in range(2):  # the design from memory, twice (the second after a run used one)
        again = run_experiment(exp_id, backend=backend, duration=1.5)
        np.testing.assert_array_equal(again.result.x, fresh.result.x)
        np.testing.assert_array_equal(again.result.u, fresh.result.u)
        assert again.report == fresh.report
        assert again.result.x is not fresh.result.x  # a new simulation, not a stored result
    assert designs.info()["hits"] == 2


def test_a_changed_option_is_a_new_design_and_edits_do_not_leak():
    designs.clear()
    lab = Session()
    first = lab.run("a2-lqr", duration=0.5)
    first.design["K"][0][0] = 123.0  # a caller editing what it got back
    tuned = lab.run("a2-lqr", Q="10,10,1,1", duration=0.5)
    again = lab.run("a2-lqr", duration=0.5)
    assert designs.info()["misses"] == 2 and designs.info()["hits"] == 1
    assert tuned.design["Q"] == np.diag([10.0, 10, 1, 1]).tolist()
    assert tuned.design["K"] != again.design["K"]
    again.design["K"][0][0] = 456.0  # and what it got back from memory
    third = lab.run("a2-lqr", duration=0.5)
    designs.clear()
    reference = lab.run("a2-lqr", duration=0.5).design  # designed afresh
    assert third.design == reference and reference["K"][0][0] not in (123.0, 456.0)
    # a float option that differs in its last bit is a different design
    _, a = designs.design(get("a5-robust"), get_course(), {"rho": 3.4})
    _, b = designs.design(get("a5-robust"), get_course(), {"rho": np.nextafter(3.4, 4.0)})
    assert designs.info()["misses"] == 3 and a["rho"] != b["rho"]


def get_course():
    from rrbot_lab.params import course

    return course()


def test_session_options_mean_what_the_command_line_means():
    lab = Session()
    exp = get("a3-observer")
    by_cli = {o.name: o for o in exp.options}["observer-poles"].parse("-20,-21,-22,-23")
    out = lab.run("a3-observer", observer_poles="-20,-21,-22,-23", x_hat0="zero", duration=0.3)
    assert out.design["observer_poles"] == [[float(p.real), 0.0] for p in by_cli]
    assert out.design["x_hat0_rule"] == "zero"
    with pytest.raises(DesignError, match=r"a2-lqr does not take 'rho'; its design options: "
                                          r"Q, R, K; run settings: .*duration"):
        lab.run("a2-lqr", rho=3)


def test_an_option_without_a_value_form_is_designed_every_time():
    class Weird:  # e.g. a user's object: no exact key, so never remembered
        def __array__(self, dtype=None, copy=None):
            return np.eye(4)

    designs.clear()
    for _ in range(2):
        designs.design(get("a2-lqr"), get_course(), {"Q": Weird()})
    assert designs.info() == {"hits": 0, "misses": 0, "unkeyable": 2, "size": 0}


def test_the_memory_keeps_the_most_recent_designs(monkeypatch):
    monkeypatch.setattr(designs, "MAX_DESIGNS", 2)
    designs.clear()
    lqr = get("a2-lqr")
    for r in ("1,1", "2,2", "1,1", "3,3"):  # "2,2" is the least recently used when "3,3" comes
        designs.design(lqr, get_course(), {"R": {o.name: o for o in lqr.options}["R"].parse(r)})
    assert designs.info() == {"hits": 1, "misses": 3, "unkeyable": 0, "size": 2}
    designs.design(lqr, get_course(), {"R": np.diag([1.0, 1.0])})
    assert designs.info()["hits"] == 2  # "1,1" was kept


def test_warm_designs_ahead_and_the_next_run_uses_it():
    designs.clear()
    lab = Session().warm("a2-lqr")
    assert designs.info()["size"] == 1
    lab.run("a2-lqr", duration=0.2)
    assert designs.info()["hits"] == 2  # warm's own short run, then this one
    with pytest.raises(DesignError, match="no run yet"):
        Session().save()
