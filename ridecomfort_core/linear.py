"""Linear-system building blocks shared by every model in the core.

* :class:`SecondOrderSystem` -- ``M q'' + C q' + K q = f`` with named DOFs.
* :class:`StateSpace` -- ``x' = A x + B w``, ``y = Cy x + Dy w`` with named
  inputs, outputs and states.
* :func:`expm` -- matrix exponential (numpy only, scaling and squaring with a
  degree-13 Pade approximant, Higham 2005).
* :class:`PolynomialInputStepper` -- exact discretisation of a state space
  for inputs that are polynomials in time within each step (zero-order hold
  is degree 0; the occupant FMU uses degree 5, the quintic through the
  position, velocity and acceleration given at the start of this and of the
  previous step, or degree 2 with its ``taylor2`` option).

Frequencies: public functions take ``f`` in Hz; ``omega`` [rad/s] appears
only inside the linear algebra.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import ModelError

__all__ = [
    "PolynomialInputStepper",
    "SecondOrderSystem",
    "StateSpace",
    "expm",
    "frequency_response",
]


@dataclass(frozen=True)
class SecondOrderSystem:
    """``M q'' + C q' + K q = f`` about static equilibrium.

    Attributes
    ----------
    M, C, K : ndarray (n, n)
        Mass [kg], damping [N.s/m] and stiffness [N/m] matrices.
    dof_names : tuple of str
        One name per generalised coordinate, e.g. ``"head.z"``.
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    dof_names: tuple

    def __post_init__(self):
        n = len(self.dof_names)
        for name in ("M", "C", "K"):
            a = getattr(self, name)
            if a.shape != (n, n):
                raise ModelError(f"{name} has shape {a.shape}, expected ({n}, {n}) for {n} DOFs")

    @property
    def n(self) -> int:
        return len(self.dof_names)

    def index(self, name: str) -> int:
        try:
            return self.dof_names.index(name)
        except ValueError:
            raise ModelError(f"unknown DOF {name!r}; known: {', '.join(self.dof_names)}") from None

    def is_symmetric(self, rtol: float = 1e-12) -> bool:
        return all(
            np.allclose(a, a.T, rtol=rtol, atol=rtol * max(1.0, np.abs(a).max())) for a in (self.M, self.C, self.K)
        )


@dataclass(frozen=True)
class StateSpace:
    """``x' = A x + B w``, ``y = Cy x + Dy w``.

    ``input_names``, ``output_names`` and ``state_names`` label the rows and
    columns; units are those of the quantities named.
    """

    A: np.ndarray
    B: np.ndarray
    Cy: np.ndarray
    Dy: np.ndarray
    input_names: tuple
    output_names: tuple
    state_names: tuple = field(default=())

    def __post_init__(self):
        n, m, p = self.A.shape[0], self.B.shape[1], self.Cy.shape[0]
        if self.A.shape != (n, n) or self.B.shape != (n, m) or self.Cy.shape != (p, n) or self.Dy.shape != (p, m):
            raise ModelError(
                f"inconsistent state-space shapes A{self.A.shape} B{self.B.shape} C{self.Cy.shape} D{self.Dy.shape}"
            )
        if len(self.input_names) != m or len(self.output_names) != p:
            raise ModelError("input/output names do not match B and C")

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def output_index(self, name: str) -> int:
        try:
            return self.output_names.index(name)
        except ValueError:
            raise ModelError(f"unknown output {name!r}") from None

    def input_index(self, name: str) -> int:
        try:
            return self.input_names.index(name)
        except ValueError:
            raise ModelError(f"unknown input {name!r}") from None

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)


def frequency_response(ss: StateSpace, f) -> np.ndarray:
    """Complex frequency response ``H(j 2 pi f)`` of shape ``(nf, p, m)``.

    ``f`` in Hz. One batched solve over all frequencies.
    """
    f = np.atleast_1d(np.asarray(f, dtype=float))
    n = ss.n_states
    s = 2j * np.pi * f
    Z = s[:, None, None] * np.eye(n) - ss.A[None, :, :]
    X = np.linalg.solve(Z, np.broadcast_to(ss.B, (len(f),) + ss.B.shape))
    return ss.Cy @ X + ss.Dy


# --- matrix exponential -------------------------------------------------------

_PADE13 = (
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
)
_THETA13 = 5.371920351148152


def expm(A: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a [13/13] Pade approximant.

    numpy-only equivalent of ``scipy.linalg.expm`` for the moderate sizes used
    here (tested against it).
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    norm = np.abs(A).sum(axis=0).max() if n else 0.0
    s = max(0, int(np.ceil(np.log2(norm / _THETA13)))) if norm > _THETA13 else 0
    A = A / (2.0**s)
    b = _PADE13
    I = np.eye(n)
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * I)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * I
    R = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        R = R @ R
    return R


class PolynomialInputStepper:
    """Exact stepping of ``x' = A x + B w`` when ``w`` is a polynomial in time
    over each step.

    Within a step of length ``h`` starting at ``t_k`` the input is
    ``w(t_k + tau) = sum_j W_j tau^j / j!`` for ``j = 0..degree``. The update
    ``x_{k+1} = Phi x_k + sum_j Gamma_j W_j`` is exact for such inputs; the
    matrices come from one exponential of an augmented matrix (Van Loan).

    Parameters
    ----------
    ss : StateSpace
    h : float
        Step length [s], > 0.
    degree : int
        0 = zero-order hold, 1 = first-order, 2 = quadratic, ... up to 5.
    """

    def __init__(self, ss: StateSpace, h: float, degree: int = 2):
        if not (h > 0 and np.isfinite(h)):
            raise ModelError(f"step size must be a positive finite number of seconds, got {h!r}")
        if degree not in (0, 1, 2, 3, 4, 5):
            raise ModelError(f"input polynomial degree must be 0..5, got {degree}")
        self.ss = ss
        self.h = float(h)
        self.degree = degree
        n, m = ss.B.shape
        d = degree + 1
        big = np.zeros((n + d * m, n + d * m))
        big[:n, :n] = ss.A
        big[:n, n : n + m] = ss.B
        for j in range(degree):
            big[n + j * m : n + (j + 1) * m, n + (j + 1) * m : n + (j + 2) * m] = np.eye(m)
        E = expm(big * self.h)
        self.Phi = E[:n, :n]
        # E[:n, n + j m : n + (j+1) m] = int_0^h e^{A(h-s)} B s^j / j! ds
        self.Gammas = [E[:n, n + j * m : n + (j + 1) * m] for j in range(d)]
        self.x = np.zeros(n)

    def reset(self, x0=None):
        self.x = np.zeros(self.ss.n_states) if x0 is None else np.array(x0, dtype=float)

    def step(self, *W) -> np.ndarray:
        """Advance one step; ``W[j]`` is the j-th time derivative of the input
        at the start of the step (missing higher derivatives are zero)."""
        x = self.Phi @ self.x
        for G, Wj in zip(self.Gammas, W):
            x += G @ Wj
        self.x = x
        return x

    def output(self, w) -> np.ndarray:
        """Outputs at the current state for input value ``w``."""
        return self.ss.Cy @ self.x + self.ss.Dy @ w
