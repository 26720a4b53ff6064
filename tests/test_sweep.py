"""rrbot sweep: Monte-Carlo robustness of one controller over perturbed robots.

Sources: issue 12 item 4 (success rate, worst case, distributions of
convergence time and peak torque, figures), DESIGN.md "Grading and sweeps"
(the CLI and the ``[[case]]`` robot file) and the sampling distribution and
summary keys documented in ``src/rrbot_lab/sweep.py``. Expected numbers are
never typed: the zero-spread sweep is checked against a second path, the
single run of ``run_experiment`` (``rrbot run``'s), and a heavier robot against
the physics (a heavier link 2 needs more gravity torque at both joints).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rrbot_lab import sweep
from rrbot_lab.batch import TaskError
from rrbot_lab.cli import main
from rrbot_lab.errors import OptionError
from rrbot_lab.experiments.registry import get
from rrbot_lab.experiments.runner import run_experiment
from rrbot_lab.params import gazebo
from rrbot_lab.sim.variation import RobotCase

#: the numbers a run and a sweep case must share exactly
SAME = ("passed", "t_converge_s", "max_abs_tau")


def _sweep(capsys, *argv) -> tuple[int, dict]:
    rc = main(["sweep", *argv, "--json", "--quiet"])
    out = capsys.readouterr().out
    return rc, (json.loads(out) if out.strip() else {})


# ----- agreement of two paths --------------------------------------------------------------
def test_zero_spread_reproduces_the_single_run(capsys, tmp_path):
    """N=8 samples with zero spread are 8 nominal robots: each case's numbers equal the
    single physics run's exactly (run_experiment, what `rrbot run --backend physics` runs)."""
    single = run_experiment("a2-lqr", backend="physics").report
    rc, s = _sweep(capsys, "a2-lqr", "--samples", "8", "--spread", "0", "--jobs", "1",
                   "--out", str(tmp_path), "--no-figures")
    assert rc == 0
    assert s["n_cases"] == 8 and s["n_errors"] == 0
    for case in s["cases"]:
        assert {k: case[k] for k in SAME} == {k: single[k] for k in SAME}
        assert case["missed"] == [k for k, c in single["checks"].items() if not c["passed"]]
        assert all(v == 0.0 for v in case["perturbation"].values())
    assert s["success_rate"] == (1.0 if single["passed"] else 0.0)
    assert s["nominal"]["checks"] == single["checks"]
    assert s["t_converge_s"]["min"] == s["t_converge_s"]["max"] == single["t_converge_s"]
    assert s["peak_tau"]["tau1"]["max"] == single["max_abs_tau"][0]
    assert s["sensitivity"] == {}  # nothing varied, nothing to be sensitive to


def test_heavier_robot_needs_more_torque(capsys, tmp_path):
    """A robot file with link 2 30 % heavier: more gravity torque to hold it up, so a larger
    peak |τ| at both joints than the nominal robot's (the physically expected direction)."""
    robots = tmp_path / "robots.toml"
    robots.write_text('[[case]]\nname = "nominal"\n\n[[case]]\nname = "heavier link 2"\n'
                      'points = 1\nset = { m2 = "+30%" }\n', encoding="utf-8")
    rc, s = _sweep(capsys, "a2-lqr", "--robots", str(robots), "--jobs", "1",
                   "--out", str(tmp_path / "out"), "--no-figures")
    assert rc == 0
    nominal, heavy = s["cases"]
    assert heavy["perturbation"]["m2"] == pytest.approx(30.0)
    assert heavy["robot"]["set"] == {"m2": "+30%"}
    assert nominal["max_abs_tau"] == s["nominal"]["max_abs_tau"]
    assert heavy["max_abs_tau"][0] > nominal["max_abs_tau"][0]
    assert heavy["max_abs_tau"][1] > nominal["max_abs_tau"][1]
    assert s["source"] == str(robots) and s["distribution"] is None


# ----- the sampling distribution -----------------------------------------------------------
def test_samples_follow_the_documented_distribution():
    """Every draw lies inside the bounds the module docstring documents; case i does not
    depend on N (its own generator) and the seed changes the draws."""
    exp = get("a2-lqr")
    spread = sweep.parse_spread(None)
    cases = sweep.draw_cases(60, spread=spread, seed=3, exp=exp)
    for case, seed in cases:
        p = sweep.perturbation(case, base=gazebo(), exp=exp)
        for group, names in sweep.PARAM_GROUPS.items():
            for n in names:
                assert abs(p[n]) <= getattr(spread, group) + 1e-9
        assert 0 <= p["noise_std"] <= spread.noise
        assert 0 <= p["torque_noise_std"] <= spread.torque_noise
        ms = p["delay"] * 1e3
        assert 0 <= ms <= spread.delay * 1e3 + 1e-9 and abs(ms - round(ms)) < 1e-9
        t, joint, size = case.impulse
        assert 0.1 * exp.duration - 1e-3 <= t <= 0.4 * exp.duration + 1e-3
        assert joint in (1, 2) and abs(size) <= spread.impulse
        assert case.x0 is None  # x0 spread is 0 by default
        assert 0 <= seed < 2**31
    assert {c.impulse[1] for c, _ in cases} == {1, 2}
    assert {round(c.delay * 1e3) for c, _ in cases} >= {0, 10}
    assert sweep.draw_cases(5, spread=spread, seed=3, exp=exp) == cases[:5]
    assert sweep.draw_cases(5, spread=spread, seed=4, exp=exp) != cases[:5]
    zero = sweep.draw_cases(3, spread=sweep.parse_spread("0"), seed=3, exp=exp)
    assert all(c == RobotCase(name=c.name) for c, _ in zero)


def test_parse_spread():
    """--spread items over the defaults: 0 switches all off, params sets the four groups."""
    assert sweep.parse_spread(None) == sweep.Spread()
    zero = sweep.parse_spread("0")
    assert all(v["value"] == 0 for v in zero.as_dict().values())
    s = sweep.parse_spread("0,params=10%,delay=0.004")
    assert (s.mass, s.length, s.inertia, s.damping, s.delay, s.noise) == \
        (10, 10, 10, 10, 0.004, 0)
    assert sweep.parse_spread("mass=35").mass == 35
    for bad, msg in (("bogus=1", "unknown key 'bogus'"), ("mass=200%", "too wide"),
                     ("length=40%", "r1 must stay inside link 1"), ("mass", "key=value"),
                     ("noise=-1", ">= 0"), ("delay=abc", "give a number")):
        with pytest.raises(OptionError, match=msg):
            sweep.parse_spread(bad)


def test_summary_keeps_crashed_cases_apart():
    """A TaskError case is listed under errors and left out of the success rate."""
    exp = get("a2-lqr")
    report = run_experiment("a2-lqr", backend="physics").report
    cases = [(RobotCase(name="a"), 1), (RobotCase(name="b"), 2)]
    s = sweep.summarize(exp=exp, backend="physics", controller=None, source="test", seed=0,
                        spread=None, cases=cases, results=[report, TaskError("OSError: gone")],
                        nominal=report, base=gazebo())
    assert s["n_errors"] == 1 and s["errors"] == [{"index": 1, "name": "b",
                                                    "error": "OSError: gone"}]
    assert s["n_passed"] + s["n_failed"] == 1
    assert s["success_rate"] == (1.0 if report["passed"] else 0.0)
    assert s["worst_case"]["name"] == "a"


def test_wilson_interval():
    """Wilson's 95 % score interval (Wilson 1927): 0/10 → [0, 0.2775], 10/10 → [0.7225, 1]."""
    lo, hi = sweep.wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.27754, abs=1e-4)
    lo, hi = sweep.wilson_interval(10, 10)
    assert lo == pytest.approx(0.72246, abs=1e-4) and hi == pytest.approx(1.0)
    assert sweep.wilson_interval(0, 0) is None


# ----- the files and the JSON --------------------------------------------------------------
def test_sweep_writes_documented_json_and_files(capsys, tmp_path):
    """A sampled sweep on a LocalCluster (2 workers): the documented keys, the same object in
    sweep.json and on stdout, figures and the HTML page, a worst case re-run identically."""
    out = tmp_path / "sw"
    rc, s = _sweep(capsys, "a2-lqr", "--samples", "6", "--seed", "5", "--jobs", "2",
                   "--out", str(out))
    assert rc == 0
    assert list(s) == list(sweep.SUMMARY_KEYS)
    for key in sweep.SUMMARY_KEYS:  # documented where users read them
        assert f"``{key}``" in sweep.__doc__
    assert json.loads((out / "sweep.json").read_text()) == s
    assert s["scheduler"] == "LocalCluster" and s["n_cases"] == 6
    assert s["distribution"]["spread"]["mass"] == {"value": 20.0, "unit": "%"}
    assert 0.0 <= s["success_rate"] <= 1.0
    lo, hi = s["success_ci95"]
    assert lo <= s["success_rate"] <= hi
    w = s["worst_case"]
    assert w["rerun_identical"] is True
    assert w["margin"] == min(c["margin"] for c in s["cases"])
    assert set(s["sensitivity"]) >= {"m1", "m2", "I2", "noise_std", "delay"}
    assert set(s["most_sensitive"]) <= set(s["sensitivity"])
    for v in s["sensitivity"].values():
        assert v["spearman_success"] is None or -1 <= v["spearman_success"] <= 1
        assert sum(b["n"] for b in v["success_by_bin"]) == 6
    tc = s["t_converge_s"]
    assert tc["n"] + tc["n_never"] == 6 and tc["limit"] == 10.0
    assert s["peak_tau"]["bounds"] == list(get("a2-lqr").torque_bounds)
    for name in ("sweep.json", "cases.csv", "index.html", "distributions.png",
                 "sensitivity.png", "worst-case.png"):
        assert (out / name).is_file() and str(out / name) in s["artifacts"]
    assert (out / "distributions.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (out / "index.html").read_text()
    assert "Success rate" in html and "data:image/png;base64," in html
    lines = (out / "cases.csv").read_text().splitlines()
    assert len(lines) == 7 and lines[0].startswith("index,name,seed,passed")
    assert not list(out.glob(".*"))  # no temporary files left by the atomic writes
    assert math.isfinite(s["wall_time_s"])


def test_user_controller_sweep(capsys, tmp_path):
    """--controller runs the user's class on every robot; zero spread equals its single run."""
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "my_controller.py"
    spec = f"{example}:MyStateFeedback"
    single = run_experiment("a2-place", backend="physics", controller=spec).report
    rc, s = _sweep(capsys, "a2-place", "--controller", spec, "--samples", "2", "--spread", "0",
                   "--jobs", "1", "--out", str(tmp_path), "--no-figures")
    assert rc == 0 and s["controller"] == spec
    assert all({k: c[k] for k in SAME} == {k: single[k] for k in SAME} for c in s["cases"])


def test_model_backend_with_noise_runs_sampled(capsys, tmp_path):
    """On the model backend, noise or delay makes every case sampled at 50 Hz (docstring)."""
    rc, s = _sweep(capsys, "a2-lqr", "--backend", "model", "--samples", "2",
                   "--spread", "0,noise=0.0005", "--jobs", "1", "--out", str(tmp_path),
                   "--no-figures")
    assert rc == 0 and s["backend"] == "model" and s["n_errors"] == 0
    assert s["nominal"]["timing"] == {"mode": "sampled", "rate_hz": 50.0, "delay_s": 0.0}
    assert all(c["status"] == "ok" for c in s["cases"])


# ----- bad options -------------------------------------------------------------------------
@pytest.mark.parametrize("argv, fragment", [
    (["a2-lqr"], "one of the arguments --robots --samples is required"),
    (["a2-lqr", "--samples", "2", "--robots", "x.toml"], "not allowed with"),
    (["a2-lqr", "--samples", "0"], "--samples must be a whole number >= 1"),
    (["a2-lqr", "--samples", "2", "--jobs", "0"], "--jobs must be a whole number >= 1"),
    (["a2-lqr", "--samples", "2", "--backend", "ros"], "invalid choice: 'ros'"),
    (["a2-lqr", "--samples", "2", "--spread", "mass=500%"], "too wide"),
    (["a2-lqr", "--samples", "2", "--spread", "wind=3"], "unknown key 'wind'"),
    (["a2-lqr", "--samples", "2", "--scheduler", "my-cluster"], "tcp://HOST:PORT"),
    (["a2-lqr", "--samples", "2", "--min-success", "2"], "--min-success must be a fraction"),
    (["a9-nothing", "--samples", "2"], "unknown experiment 'a9-nothing'"),
    (["a2-lqr", "--robots", "does-not-exist.toml"], "does-not-exist.toml"),
    (["a2-lqr", "--samples", "2", "--controller", "nope.py:X"], "file not found"),
])
def test_bad_options_are_one_line_errors(argv, fragment, capsys, tmp_path):
    """Bad input: one line on stderr, exit 2, nothing on stdout (cli.py's contract)."""
    try:
        rc = main(["sweep", *argv, "--out", str(tmp_path), "--quiet"])
    except SystemExit as exc:  # argparse's own errors exit from inside the parser
        rc = exc.code
    cap = capsys.readouterr()
    assert rc == 2, cap.err
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rrbot: error:") and fragment in lines[0]
    assert not (tmp_path / "sweep.json").exists()


def test_spread_with_a_robot_file_is_an_error(capsys, tmp_path):
    """--spread shapes drawn samples only; with --robots it is a one-line error."""
    robots = tmp_path / "r.toml"
    robots.write_text('[[case]]\nname = "a"\n', encoding="utf-8")
    rc = main(["sweep", "a2-lqr", "--robots", str(robots), "--spread", "0", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "--spread shapes --samples" in err and len(err.strip().splitlines()) == 1


def test_min_success_sets_the_exit_status(capsys, tmp_path):
    """--min-success: exit 1 below the threshold, 0 at or above it."""
    robots = tmp_path / "r.toml"
    robots.write_text('[[case]]\nname = "much heavier"\nset = { m1 = "+50%", m2 = "+50%" }\n'
                      '\n[[case]]\nname = "nominal"\n', encoding="utf-8")
    argv = ["a2-lqr", "--robots", str(robots), "--jobs", "1", "--out", str(tmp_path / "o"),
            "--no-figures"]
    rc, s = _sweep(capsys, *argv)
    rate = s["success_rate"]
    assert rc == 0 and rate is not None
    assert np.isclose(rate, sum(c["passed"] for c in s["cases"]) / 2)
    rc, _ = _sweep(capsys, *argv, "--min-success", str(min(1.0, rate + 0.01)))
    assert rc == (1 if rate < 1.0 else 0)
    rc, _ = _sweep(capsys, *argv, "--min-success", str(rate))
    assert rc == 0


def test_a_batch_task_gives_each_case_the_report_run_case_gives():
    """run_cases (one task, the robots batched: MuJoCo's rollout) against run_case per robot:
    the reports are identical (the same physics steps, the same controller arithmetic)."""
    from rrbot_lab.sweep import batch_chunks, draw_cases, parse_spread, run_case, run_cases

    cases = draw_cases(4, spread=parse_spread(None), seed=9, exp=get("a2-lqr"))
    batched = run_cases("a2-lqr", "physics", None, cases)
    assert batched == [run_case("a2-lqr", "physics", None, c, s) for c, s in cases]
    assert batch_chunks(5000, jobs=1, scheduler=None) == 1000
    assert batch_chunks(100, jobs=2, scheduler=None) == 25
