r"""Many LQR problems at once: the continuous-time Riccati equation for a stack of (A, B).

A gain-scheduled LQR needs one Riccati solution per speed.  :func:`control.lqr` solves one
problem per call (a QZ decomposition of a 9 × 9 pencil, about 1 ms here); :func:`lqr_batch`
solves all speeds in a few NumPy calls on stacked arrays:

1. **Hamiltonian.**  The stabilising solution :math:`P` of
   :math:`A^T P + P A - P G P + Q = 0`, :math:`G = B R^{-1} B^T`, spans the stable invariant
   subspace of :math:`H = [[A, -G], [-Q, -A^T]]`: if the columns of :math:`[X_1; X_2]` are the
   eigenvectors of the four eigenvalues with negative real part, :math:`P = X_2 X_1^{-1}`
   (real and symmetric up to roundoff: its real part is taken and it is symmetrised).  One
   :func:`numpy.linalg.eig` call on the stacked 8 × 8 matrices does every speed.  Before that
   the off-diagonal blocks are balanced (:math:`P = \alpha \tilde P` solves the equation with
   :math:`Q/\alpha` and :math:`\alpha G`, :math:`\alpha = \sqrt{\max|Q| / \max|G|}`): torque
   vectoring in N·m makes :math:`G` some 10⁻⁸ of :math:`Q`.
2. **Polish.**  Where the relative residual of the equation is above roundoff
   (``POLISH_ABOVE``), Newton–Kleinman steps follow: :math:`A_c = A - G P`, then
   :math:`A_c^T P' + P' A_c = -(Q + P G P)`, solved as one stacked 16 × 16 linear system per
   speed.  Newton converges quadratically from a good start, so the size of its last
   correction measures how many digits are left to gain.
3. **Criterion.**  A speed is *accepted* when the Hamiltonian has no eigenvalue within
   ``SPLIT`` × its largest eigenvalue's modulus of the imaginary axis (near it the stabilising
   solution is ill-conditioned or does not exist: an uncontrollable or unweighted mode on the
   axis), :math:`X_1` is invertible and :math:`P` finite (it is not when (A, B) is not
   stabilisable), the last Newton correction is at most ``CONVERGED`` relative to :math:`P`
   (at most ``NEWTON_STEPS`` steps), and :math:`A - B L` is Hurwitz.  Everything else is
   reported as not accepted: the caller solves those speeds one by one with
   :func:`control.lqr`, which also says precisely why a speed has no LQR.

Measured on the course model over the ranges of the ``LQRTuner`` sliders (tests/test_riccati.py):
accepted gains equal :func:`control.lqr`'s to 1e-8 relative (mostly 1e-12) wherever
:func:`control.lqr` solves its own equation to roundoff; where it does not (weights so small
that the gain is ~1e-5 N·m per state unit), the accepted gain is the one Newton's method
converges to from :func:`control.lqr`'s answer.  Slider corners with weights 10⁸ apart and
R = 10⁻³ are rejected at some speeds (Newton stalls: the problem itself is ill-conditioned
there) and go to :func:`control.lqr`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from . import _validate as V
from ._lqr_checks import LQRError, check_Q, check_R

__all__ = ["RiccatiBatch", "lqr_batch", "POLISH_ABOVE", "CONVERGED", "SPLIT", "NEWTON_STEPS",
           "MAX_BATCH"]

#: relative residual above which the eigenvector solution is polished by Newton steps: the
#: residual of a well-conditioned 4-state solution in double precision is ~1e-16 … 1e-14
POLISH_ABOVE = 1e-13
#: a polished solution is accepted when Newton's last correction is at most this, relative: the
#: iteration has then reached its roundoff floor, far below the 1e-8 the results must match
CONVERGED = 1e-10
#: at most this many Newton steps (from the eigenvector start, 1–2 reach the floor when the
#: problem is well-conditioned; more do not help where the floor itself is high)
NEWTON_STEPS = 3
#: Hamiltonian eigenvalues closer to the imaginary axis than SPLIT × max |λ| are refused: a
#: few thousand times the roundoff of a real part (eigenvalues of the weighted models span up to
#: nine decades, so a larger margin would refuse well-posed problems)
SPLIT = 1e-12
#: most problems of one :func:`lqr_batch` (about 25 µs and 3 kB each: 1e5 problems take some
#: 2-3 s and a few hundred MB)
MAX_BATCH = 100_000


@dataclasses.dataclass(frozen=True)
class RiccatiBatch:
    """Solutions of the Riccati equation for a stack of problems (see the module docstring).

    Attributes
    ----------
    L : ndarray, shape (n, m, 4)
        Gains ``R⁻¹ Bᵀ P`` (zero where not accepted).
    P : ndarray, shape (n, 4, 4)
        Stabilising solutions, symmetric (zero where not accepted).
    accepted : ndarray of bool, shape (n,)
        Where the solution passed the criterion; solve the others one by one.
    polished : ndarray of bool, shape (n,)
        Where Newton steps were taken.
    eigenvalues : ndarray, shape (n, 4), complex
        Eigenvalues of the closed loop ``A - B L`` [1/s], unordered (NaN where not accepted).
    """

    L: np.ndarray
    P: np.ndarray
    accepted: np.ndarray
    polished: np.ndarray
    eigenvalues: np.ndarray


def lqr_batch(A: Any, B: Any, Q: Any, R: Any) -> RiccatiBatch:
    """LQR gains for a stack of plants ``(A[k], B[k])`` with one Q and R.

    Parameters
    ----------
    A : array_like, shape (n, 4, 4)
        Finite; 1 to :data:`MAX_BATCH` problems.
    B : array_like, shape (n, 4, m)
        Finite, the same n as ``A``.
    Q : array_like, shape (4, 4) or (4,)
        Symmetric, positive semi-definite (four numbers: its diagonal), as
        :func:`labkit.lqr.design` takes it.
    R : float or array_like, shape (m, m)
        Symmetric, positive definite (a number: ``R·I``; for m = 2 also two diagonal entries),
        as :func:`labkit.lqr.design` takes it.

    Returns
    -------
    RiccatiBatch

    Raises
    ------
    LQRError
        Naming the argument, its shape or value and what is accepted: A or B not numbers, of
        the wrong shape, with NaN or infinite entries, or too many problems; Q or R as
        :func:`labkit.lqr.design` refuses them (wrong size, negative or non-symmetric Q, Q not
        positive semi-definite, R not positive definite).
    """
    A, B, Q, R = _checked(A, B, Q, R)
    return _lqr_batch(A, B, Q, R)


def _checked(A: Any, B: Any, Q: Any, R: Any) -> tuple[np.ndarray, ...]:
    """The arguments of :func:`lqr_batch` as float arrays, or an :class:`LQRError` naming one."""
    a = V.real_array(A, "A", finite=False, what="a stack of 4 × 4 state matrices (numbers)",
                     error=LQRError)
    if a.ndim != 3 or a.shape[1:] != (4, 4) or a.shape[0] == 0:
        raise LQRError(f"A must be a stack of 4 × 4 state matrices, shape (n, 4, 4) with n ≥ 1 "
                       f"(one per problem; A[None] for one), got shape {a.shape}")
    V.at_most(a.shape[0], MAX_BATCH, f"lqr_batch: A holds {a.shape[0]} problems (about 25 µs "
              "and 3 kB each)", "solve them in batches of fewer problems",
              limit_name="labkit.riccati.MAX_BATCH", error=LQRError)
    b = V.real_array(B, "B", finite=False, what="a stack of 4 × m input matrices (numbers)",
                     error=LQRError)
    if b.ndim != 3 or b.shape[:2] != (a.shape[0], 4) or b.shape[2] == 0:
        raise LQRError(f"B must be a stack of input matrices of shape (n, 4, m) with the n = "
                       f"{a.shape[0]} of A and m ≥ 1 inputs, got shape {b.shape}")
    for name, x in (("A", a), ("B", b)):
        bad = np.argwhere(~np.isfinite(x))
        if bad.size:
            where = ", ".join(str(int(i)) for i in bad[0])
            raise LQRError(f"{name} must be finite: {name}[{where}] is {x[tuple(bad[0])]}")
    return a, b, check_Q(Q), check_R(R, b.shape[2])


def _lqr_batch(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> RiccatiBatch:
    """:func:`lqr_batch` without checking its arguments: for callers whose A, B, Q and R are
    checked already (``lqr.closed_loop_sweep``: checking costs ~40 µs, some 5 % of a sweep of
    the tuner's 25 speeds)."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n_speeds, n = A.shape[0], A.shape[-1]
    Rinv = np.linalg.inv(R)
    Bt = _T(B)
    G = B @ (Rinv @ Bt)
    g_max, q_max = np.abs(G).max(axis=(1, 2)), float(np.abs(Q).max())
    alpha = np.ones(n_speeds)
    both = (g_max > 0) & (q_max > 0)
    alpha[both] = np.sqrt(q_max / g_max[both])
    a = alpha[:, None, None]
    H = np.empty((n_speeds, 2 * n, 2 * n))
    H[:, :n, :n] = A
    H[:, :n, n:] = -G * a
    H[:, n:, :n] = -Q / a
    H[:, n:, n:] = -_T(A)
    w, V = np.linalg.eig(H)
    order = np.argsort(w.real, axis=1)
    re = np.take_along_axis(w.real, order, axis=1)
    margin = SPLIT * np.abs(w).max(axis=1)
    accepted = (re[:, n - 1] < -margin) & (re[:, n] > margin)
    X = np.take_along_axis(V, order[:, None, :n], axis=2)
    X1, X2 = X[:, :n], X[:, n:]
    X1[~accepted] = np.eye(n)              # refused already: keep the stacked solve regular
    P = _right_divide(X2, X1, accepted).real * a
    P = 0.5 * (P + _T(P))
    accepted &= np.isfinite(P).all(axis=(1, 2))
    P[~accepted] = 0.0

    todo = accepted & ~(_residual(A, G, Q, P) <= POLISH_ABOVE)
    polished = todo.copy()
    for _ in range(NEWTON_STEPS):
        if not todo.any():
            break
        k = np.flatnonzero(todo)
        Pk = P[k]
        new = _lyapunov(A[k] - G[k] @ Pk, Q + Pk @ G[k] @ Pk)   # NaN where singular
        change = _relative(np.abs(new - Pk).max(axis=(1, 2)), np.abs(new).max(axis=(1, 2)))
        P[k] = new
        todo[k] = ~(change <= CONVERGED)
    accepted &= ~todo
    P[~accepted] = 0.0
    L = Rinv @ Bt @ P
    eig = np.linalg.eigvals(A - B @ L)
    accepted &= eig.real.max(axis=1) < 0
    L[~accepted] = 0.0
    P[~accepted] = 0.0
    eig[~accepted] = np.nan
    return RiccatiBatch(L, P, accepted, polished, eig)


# ---------------------------------------------------------------------------------------------
# private helpers


def _T(X: np.ndarray) -> np.ndarray:
    return np.swapaxes(X, -1, -2)


def _right_divide(X2: np.ndarray, X1: np.ndarray, accepted: np.ndarray) -> np.ndarray:
    """``X2 @ inv(X1)`` for each matrix of the stack; a singular ``X1`` clears ``accepted``."""
    try:
        return _T(np.linalg.solve(_T(X1), _T(X2)))
    except np.linalg.LinAlgError:             # exactly singular somewhere: find where
        out = np.zeros_like(X2)
        for k in range(X1.shape[0]):
            try:
                out[k] = np.linalg.solve(X1[k].T, X2[k].T).T
            except np.linalg.LinAlgError:
                accepted[k] = False
        return out


def _residual(A: np.ndarray, G: np.ndarray, Q: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Relative residual of ``Aᵀ P + P A - P G P + Q = 0`` per problem (max norm over terms)."""
    AP = _T(A) @ P
    PGP = P @ G @ P
    residual = np.abs(AP + _T(AP) - PGP + Q).max(axis=(1, 2))
    scale = 2 * np.abs(AP).max(axis=(1, 2)) + np.abs(PGP).max(axis=(1, 2)) + np.abs(Q).max()
    return _relative(residual, scale)


def _relative(size: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``size / scale``, 0 where both are 0 (Q = 0 on a stable plant: P = 0 exactly), NaN for
    non-finite input."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where((size == 0) & (scale == 0), 0.0, size / scale)


def _lyapunov(Ac: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Symmetric ``X`` with ``Acᵀ X + X Ac = -W`` for each matrix of the stack (Kronecker form);
    NaN where that system is singular."""
    k, n = Ac.shape[0], Ac.shape[-1]
    eye = np.eye(n)
    # (Acᵀ X + X Ac)[i, j] = Σ_ab (Acᵀ[i, a] δ[j, b] + δ[i, a] Ac[b, j]) X[a, b]
    K = _T(Ac)[:, :, None, :, None] * eye[None, None, :, None, :] \
        + eye[None, :, None, :, None] * _T(Ac)[:, None, :, None, :]
    K, rhs = K.reshape(k, n * n, n * n), -W.reshape(k, n * n, 1)
    try:
        x = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:             # exactly singular somewhere (A_c not stable)
        x = np.full_like(rhs, np.nan)
        for j in range(k):
            try:
                x[j] = np.linalg.solve(K[j], rhs[j])
            except np.linalg.LinAlgError:
                pass
    X = x.reshape(k, n, n)
    return 0.5 * (X + _T(X))
