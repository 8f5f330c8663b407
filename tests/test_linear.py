"""Linear core: matrix exponential, frequency response and exact stepping,
against closed forms."""

import numpy as np
import pytest
import scipy.linalg

from ridecomfort_core.errors import ModelError
from ridecomfort_core.linear import PolynomialInputStepper, StateSpace, expm, frequency_response


@pytest.mark.parametrize("scale", [1e-3, 1.0, 30.0, 400.0])
def test_expm_matches_scipy(scale):
    rng = np.random.default_rng(1)
    A = rng.normal(size=(12, 12)) * scale / 12
    np.testing.assert_allclose(
        expm(A), scipy.linalg.expm(A), rtol=1e-9, atol=1e-12 * np.abs(scipy.linalg.expm(A)).max()
    )


def one_dof(m=10.0, c=200.0, k=40000.0):
    """Base-excited oscillator: x = [q, q'], w = [u, u'], y = [q, q'']."""
    A = np.array([[0, 1], [-k / m, -c / m]])
    B = np.array([[0, 0], [k / m, c / m]])
    Cy = np.array([[1.0, 0.0], [-k / m, -c / m]])
    Dy = np.array([[0.0, 0.0], [k / m, c / m]])
    return StateSpace(A, B, Cy, Dy, ("u", "du"), ("q", "acc"))


def test_one_dof_base_transmissibility_closed_form():
    m, c, k = 10.0, 200.0, 40000.0
    ss = one_dof(m, c, k)
    f = np.linspace(0.1, 30, 300)
    w = 2 * np.pi * f
    H = frequency_response(ss, f)
    # input u and u' = j w u: transmissibility q/u
    T = H[:, 0, 0] + 1j * w * H[:, 0, 1]
    closed = (k + 1j * w * c) / (k - m * w**2 + 1j * w * c)
    np.testing.assert_allclose(T, closed, rtol=1e-12)


def test_stepper_exact_for_quadratic_input():
    # x' = -a x + b u with u(t) = t^2/2 -> closed form solution from x(0) = 0
    a, b = 3.0, 2.0
    ss = StateSpace(np.array([[-a]]), np.array([[b]]), np.eye(1), np.zeros((1, 1)), ("u",), ("x",))
    T = 1.7

    def exact(t):
        # x = b * (t^2/(2a) - t/a^2 + 1/a^3 - e^{-a t}/a^3)
        return b * (t**2 / (2 * a) - t / a**2 + 1 / a**3 - np.exp(-a * t) / a**3)

    for h in (0.1, 0.017):
        st = PolynomialInputStepper(ss, h, degree=2)
        n = int(round(T / h))
        for k in range(n):
            t = k * h
            st.step(np.array([t * t / 2]), np.array([t]), np.array([1.0]))
        assert st.x[0] == pytest.approx(exact(n * h), rel=1e-10)


def test_stepper_rejects_bad_step():
    ss = one_dof()
    for h in (0.0, -1e-3, float("nan"), float("inf")):
        with pytest.raises(ModelError, match="step size"):
            PolynomialInputStepper(ss, h)
