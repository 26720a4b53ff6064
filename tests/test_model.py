"""The symbolic derivation and the numeric model generated from it.

Sources: the closed form of M and g in DESIGN.md; Lagrangian mechanics
(M symmetric positive definite, Ṁ − 2C skew-symmetric, Y α = M q̈ + C q̇ + g);
DESIGN.md's linearization at the upward equilibrium.
"""

from __future__ import annotations

import numpy as np
import pytest

from rrbot_lab.model.numeric import RobotModel, wrap
from rrbot_lab.params import course, gazebo


def random_states(rng, n=50):
    q = rng.uniform(-np.pi, np.pi, (n, 2))
    dq = rng.uniform(-5, 5, (n, 2))
    ddq = rng.uniform(-20, 20, (n, 2))
    return q, dq, ddq


def test_M_and_g_match_the_closed_form(rng):
    # DESIGN.md: M = [[a + 2b c2, d + b c2], [d + b c2, d]], a=1.573, b=0.45, d=0.2865;
    # g = [-14.2245 s1 - 4.4145 s12, -4.4145 s12] (θ from the upward vertical)
    m = RobotModel(course())
    a, b, d = 1.573, 0.45, 0.2865
    for q, _, _ in zip(*random_states(rng), strict=True):
        c2 = np.cos(q[1])
        M = np.array([[a + 2 * b * c2, d + b * c2], [d + b * c2, d]])
        np.testing.assert_allclose(m.M(q), M, atol=1e-12)
        s1, s12 = np.sin(q[0]), np.sin(q[0] + q[1])
        np.testing.assert_allclose(m.g(q), [-14.2245 * s1 - 4.4145 * s12, -4.4145 * s12],
                                   atol=1e-12)


@pytest.mark.parametrize("params", [course(), gazebo()], ids=["course", "gazebo"])
def test_M_spd_and_Mdot_minus_2C_skew(rng, params):
    m = RobotModel(params)
    for q, dq, _ in zip(*random_states(rng), strict=True):
        M = m.M(q)
        np.testing.assert_allclose(M, M.T, atol=0)
        assert np.all(np.linalg.eigvalsh(M) > 0)
        N = m.M_dot(q, dq) - 2 * m.C(q, dq)
        np.testing.assert_allclose(N + N.T, 0, atol=1e-12)
        # Ṁ from a central finite difference along q̇ agrees with the generated Ṁ
        h = 1e-6
        Md = (m.M(q + h * dq) - m.M(q - h * dq)) / (2 * h)
        np.testing.assert_allclose(Md, m.M_dot(q, dq), atol=1e-8)


@pytest.mark.parametrize("params", [course(), gazebo()], ids=["course", "gazebo"])
def test_regressor_times_alpha_is_the_rigid_body_torque(rng, params):
    m = RobotModel(params)
    D = m.D()
    for q, dq, ddq in zip(*random_states(rng), strict=True):
        rigid = m.M(q) @ ddq + m.C(q, dq) @ dq + m.g(q)
        np.testing.assert_allclose(m.Y(q, dq, ddq) @ m.alpha, rigid, atol=1e-10)
        np.testing.assert_allclose(m.inverse_dynamics(q, dq, ddq), rigid + D @ dq, atol=1e-10)


def test_forward_and_inverse_dynamics_are_inverse(rng):
    m = RobotModel(gazebo())
    for q, dq, ddq in zip(*random_states(rng), strict=True):
        u = m.inverse_dynamics(q, dq, ddq)
        np.testing.assert_allclose(m.forward_dynamics(q, dq, u), ddq, atol=1e-9)


def test_linearization_at_upward_matches_design_reference():
    # DESIGN.md: eigenvalues ±7.1676, ±2.7129; lower half of B
    A, B = RobotModel(course()).jacobian(np.zeros(4), np.zeros(2))
    ev = np.sort(np.linalg.eigvals(A).real)
    np.testing.assert_allclose(ev, [-7.1676, -2.7129, 2.7129, 7.1676], atol=5e-5)
    np.testing.assert_allclose(B[2:], [[1.7250, -4.4345], [-4.4345, 14.8902]], atol=5e-5)
    np.testing.assert_allclose(B[:2], 0)


def test_jacobian_agrees_with_finite_differences(rng):
    m = RobotModel(gazebo())
    x, u = rng.uniform(-2, 2, 4), rng.uniform(-5, 5, 2)
    A, B = m.jacobian(x, u)
    h = 1e-6
    A_fd = np.column_stack([(m.f(x + h * e, u) - m.f(x - h * e, u)) / (2 * h) for e in np.eye(4)])
    B_fd = np.column_stack([(m.f(x, u + h * e) - m.f(x, u - h * e)) / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(A, A_fd, atol=1e-6)
    np.testing.assert_allclose(B, B_fd, atol=1e-6)


def test_symbolic_euler_lagrange_equals_manipulator_form():
    # d/dt ∂L/∂q̇ − ∂L/∂q computed directly from T and V equals M q̈ + C q̇ + g
    import sympy as sp

    from rrbot_lab.model.symbolic import derive

    s = derive()
    t = sp.Symbol("t")
    qt = [sp.Function(f"q{i}")(t) for i in (1, 2)]
    sub = {s.q[i]: qt[i] for i in range(2)} | {s.dq[i]: qt[i].diff(t) for i in range(2)}
    L = (s.T - s.V).subs(sub, simultaneous=True)
    back = {qt[i].diff(t, 2): s.ddq[i] for i in range(2)}
    back |= {qt[i].diff(t): s.dq[i] for i in range(2)}
    back |= {qt[i]: s.q[i] for i in range(2)}
    for i in range(2):
        el = (L.diff(qt[i].diff(t)).diff(t) - L.diff(qt[i])).subs(back)
        manip = (s.M * s.ddq + s.C * s.dq + s.G)[i]
        assert sp.simplify(sp.expand(el - manip)) == 0
    # the regressor depends only on the base parameters α (and g)
    phys = {s.p(n) for n in ("l1", "r1", "r2", "m1", "m2", "I1", "I2")}
    assert not (s.Y.free_symbols & phys)
    tex = s.as_latex()
    assert set(tex) >= {"M", "C", "g", "f", "Y", "alpha"} and "\\cos" in tex["M"]


def test_wrap_interval():
    # DESIGN.md: errors wrapped to (−π, π]
    assert wrap(np.pi) == pytest.approx(np.pi)
    assert wrap(-np.pi) == pytest.approx(np.pi)
    assert wrap(3 * np.pi / 2) == pytest.approx(-np.pi / 2)
    np.testing.assert_allclose(wrap(np.array([0.1, 2 * np.pi + 0.1])), [0.1, 0.1])


def test_generated_model_is_cached(tmp_path, monkeypatch):
    # a second load reads the cache file: no derivation (no SymPy import) needed
    import subprocess
    import sys

    env = {"RRBOT_CACHE_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    code = ("import sys; from rrbot_lab.model.numeric import RobotModel; RobotModel('course'); "
            "print('sympy' in sys.modules)")
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                           check=True)
    second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                            check=True)
    assert first.stdout.strip() == "True" and second.stdout.strip() == "False"
    assert len(list(tmp_path.glob("rrbot_model_*.py"))) == 1


def test_model_pickles_by_parameters(rng):
    # controllers holding a model are sent to other processes (ROS backend, lab workers)
    import pickle

    m = RobotModel(gazebo())
    m2 = pickle.loads(pickle.dumps(m))
    q, dq, ddq = (rng.uniform(-2, 2, 2) for _ in range(3))
    assert m2.params == m.params
    np.testing.assert_array_equal(m2.inverse_dynamics(q, dq, ddq), m.inverse_dynamics(q, dq, ddq))


def test_symbolic_linearization_matches_the_numeric_jacobian():
    # two routes to A, B at the upward equilibrium: symbolic ∂f/∂x (report) vs generated code
    from rrbot_lab.model.symbolic import PARAM_NAMES, derive

    s = derive()
    A_sym, B_sym = s.linearization()
    p = gazebo()
    vals = {sym: getattr(p, n) for sym, n in zip(s.params, PARAM_NAMES, strict=True)}
    A, B = RobotModel(p).jacobian(np.zeros(4), np.zeros(2))
    np.testing.assert_allclose(np.array(A_sym.subs(vals), dtype=float), A, atol=1e-12)
    np.testing.assert_allclose(np.array(B_sym.subs(vals), dtype=float), B, atol=1e-12)
