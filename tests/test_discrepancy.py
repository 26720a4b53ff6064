"""The a1 model-vs-robot discrepancy, cause by cause (sim/discrepancy.py).

Expected values: agreement of the two implementations (SymPy model at rtol
1e-10 vs MuJoCo) where the model is the URDF; the Euler integrator's first
order accuracy; and the known chaos of the undamped double pendulum
(positive growth rate), against the damped arm's contraction.
"""

from __future__ import annotations

import numpy as np
import pytest

from rrbot_lab.sim.discrepancy import gap_stats, passive_discrepancy
from rrbot_lab.sim.result import SimResult


@pytest.fixture(scope="module")
def study():
    return passive_discrepancy(duration=10.0)


def test_gap_closes_cause_by_cause(study):
    c = study["causes"]
    assert list(c) == ["course", "course + 0.9 m spacing", "course + damping",
                       "course + spacing + damping", "gazebo"]
    # the course model is nothing like the robot within a fraction of a second
    assert c["course"]["max_deg"] > 170 and c["course"]["t_exceeds_1deg_s"] < 0.3
    # damping is the dominant cause; spacing matters once damping is in
    assert c["course + damping"]["rms_deg"] < 0.2 * c["course"]["rms_deg"]
    assert 5 < c["course + damping"]["max_deg"] < 40
    assert c["course + spacing + damping"]["rms_deg"] < 0.01 * c["course + damping"]["rms_deg"]
    # the URDF-computed model stays within Euler's first-order error (~0.17°) all along
    assert c["gazebo"]["max_deg"] < 0.25 and c["gazebo"]["t_exceeds_1deg_s"] is None
    assert study["agreement_s"] == 10.0
    assert c["gazebo"]["params"]["l1"] == pytest.approx(0.9)


def test_what_is_left_is_the_integrator(study):
    """RK4 physics vs the gazebo model: ~0.004°, 40x below Euler's gap (sensor masses remain)."""
    assert study["integrator"]["max_deg"] < 0.01
    assert study["integrator"]["max_deg"] < study["causes"]["gazebo"]["max_deg"] / 20


def test_damped_arm_contracts_undamped_arm_is_chaotic(study):
    g = study["growth"]
    assert g["damped"]["lambda_per_s"] < 0 and g["damped"]["gap_end_rad"] < 1e-9
    assert 1.5 < g["undamped"]["lambda_per_s"] < 3.5  # measured 2.24 1/s
    # without damping the same Euler error parts model and robot within seconds
    t_part = study["undamped"]["t_exceeds_1deg_s"]
    assert t_part is not None and 0.5 < t_part < 3.0


def test_results_are_there_for_plotting(study):
    r = study["results"]
    for key in ("physics", "physics_rk4", "course", "gazebo", "undamped_model",
                "undamped_physics"):
        assert isinstance(r[key], SimResult) and len(r[key].t) == 10001
    assert r["physics"].backend == "physics" and r["gazebo"].backend == "model"


def test_gap_stats_on_known_offsets():
    """Closed form: a constant 2° offset on one joint: RMS over both joints = sqrt(2)°."""
    t = np.linspace(0, 1, 11)
    x = np.zeros((11, 4))
    a = SimResult(t=t, x=x, u=np.zeros((11, 2)), backend="model", plant="course")
    y = x.copy()
    y[:, 0] = np.radians(2.0)
    y[6:, 0] += 2 * np.pi  # a full turn is no gap
    b = SimResult(t=t, x=y, u=np.zeros((11, 2)), backend="model", plant="course")
    s = gap_stats(a, b)
    assert s["rms_deg"] == pytest.approx(np.sqrt(2.0)) and s["max_deg"] == pytest.approx(2.0)
    assert s["t_exceeds_1deg_s"] == 0.0
    with pytest.raises(ValueError, match="duration"):
        passive_discrepancy(duration=0.0)
