"""The one-pass coupled step's matrix (ridecomfort_core.stepping.coupled_step_matrix)
against closed forms: two integrators coupled into an oscillator, the
explicit (Jacobi) and the symplectic (Gauss-Seidel) Euler scheme."""

from __future__ import annotations

import numpy as np
import pytest

from ridecomfort_core.linear import StateSpace
from ridecomfort_core.stepping import ExactLinearStepper, InputExtension, coupled_step_matrix


def _integrator():
    """``x' = u``, output ``x``; the input held over each step."""
    ss = StateSpace(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)), ("u",), ("x",))
    return ExactLinearStepper(ss, InputExtension(1, [], [("held", 0)], hermite=False), rows=[0]), ["u"], ["x"]


@pytest.mark.parametrize("h", [0.01, 0.1, 0.5])
def test_jacobi_is_explicit_euler_and_gauss_seidel_symplectic_euler(h):
    """a' = b and b' = -a (b's input is minus a's output: a sign part),
    inputs held over the step. Jacobi: [[1, h], [-h, 1]], |lambda| =
    sqrt(1 + h^2), unstable at any step; Gauss-Seidel (a first, b reading
    a's new value): [[1, h], [-h, 1 - h^2]], determinant 1, |lambda| = 1 for
    h < 2."""
    neg = StateSpace(np.zeros((1, 1)), -np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)), ("u",), ("x",))
    parts = {
        "a": _integrator(),
        "b": (ExactLinearStepper(neg, InputExtension(1, [], [("held", 0)], hermite=False), rows=[0]), ["u"], ["x"]),
    }
    links = [("a", "u", "b", "x"), ("b", "u", "a", "x")]
    jacobi = coupled_step_matrix(parts, links, h)
    gs = coupled_step_matrix(parts, links, h, order=["a", "b"])
    # the states are the first entry of each part's block [x, u(t_k-1), u(t_k-2)]
    xa, xb = 0, 3
    np.testing.assert_allclose(jacobi[np.ix_([xa, xb], [xa, xb])], [[1, h], [-h, 1]], atol=1e-14)
    np.testing.assert_allclose(gs[np.ix_([xa, xb], [xa, xb])], [[1, h], [-h, 1 - h * h]], atol=1e-14)
    assert np.abs(np.linalg.eigvals(jacobi)).max() == pytest.approx(np.sqrt(1 + h * h), rel=1e-12)
    assert np.abs(np.linalg.eigvals(gs)).max() == pytest.approx(1.0, rel=1e-7)
    # a start-of-step link under Gauss-Seidel is Jacobi's
    assert np.array_equal(coupled_step_matrix(parts, [links[0], (*links[1], True)], h, order=["a", "b"]), jacobi)


def test_end_timing_and_mismatched_names_are_refused():
    st, ins, _outs = _integrator()
    with pytest.raises(ValueError, match="1 input and 2 output names"):
        coupled_step_matrix({"a": (st, ins, ["x", "y"])}, [], 0.1)
    ss = StateSpace(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)), ("u",), ("x",))
    end = ExactLinearStepper(ss, InputExtension(2, [(0, 1)], [(0, 0)], hermite=True), rows=[0], end_timing=True)
    with pytest.raises(ValueError, match="a: coupled_step_matrix is for start timing"):
        coupled_step_matrix({"a": (end, ["u", "du"], ["x"])}, [], 0.1)
