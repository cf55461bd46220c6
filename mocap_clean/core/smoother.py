"""Fixed-interval (zero-lag) smoother for a polynomial motion model.

Model, per axis: the scaled state u = [s, T s', T^2 s'', ...] (p terms; position and its
derivatives scaled to metres so the algebra is well conditioned at any fps) follows
u[k+1] = F u[k] + noise of covariance (R / lam[k]) Qn, driven by white noise of density q on
the p-th derivative; s[k] is observed with white noise of variance R / w[k]. The dimensionless
lam = R / (q T^(2p-1)) sets the smoothing. The maximum a-posteriori track (equal to the
Rauch-Tung-Striebel smoother) minimises

    sum_k w[k] (y[k] - s[k])^2 + sum_k lam[k] (u[k+1] - F u[k])^T Qn^-1 (u[k+1] - F u[k])

whose normal equations are block tridiagonal (p x p blocks), solved by cyclic reduction.
A weight of 0 is a missing frame, bridged by the model.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .blocktri import factor_block_tridiagonal, solve_factored

#: Order of the motion model: the white noise drives the ORDER-th derivative of position
#: (3: constant acceleration driven by white jerk; 4: constant jerk driven by white snap).
ORDER = 3


@lru_cache(maxsize=8)
def model_matrices(order: int = ORDER) -> tuple[np.ndarray, np.ndarray]:
    """F (Taylor step) and Qn (one step's noise covariance in units of q T^(2p-1))."""
    f = np.zeros((order, order))
    qn = np.zeros((order, order))
    for i in range(order):
        for j in range(order):
            if j >= i:
                f[i, j] = 1.0 / math.factorial(j - i)
            qn[i, j] = 1.0 / (
                (2 * order - 1 - i - j)
                * math.factorial(order - 1 - i)
                * math.factorial(order - 1 - j)
            )
    return f, qn


@lru_cache(maxsize=8)
def _model_products(order: int) -> tuple[np.ndarray, ...]:
    """(F, Omega = Qn^-1, F^T Omega F, Omega F, F^T) of the model, computed once per order (they
    were recomputed on every solve: a noticeable part of a whole-body clean's time)."""
    f, qn = model_matrices(order)
    omega = np.linalg.inv(qn)
    for a in (f, omega):
        a.setflags(write=False)
    return f, omega, f.T @ omega @ f, omega @ f, f.T


#: Largest smoothing solved in one step; stiffer ones get a correction step (see smooth).
LAM_WELL_CONDITIONED = 10.0


def smooth(
    y: np.ndarray,
    weights: np.ndarray,
    lam: np.ndarray,
    order: int = ORDER,
    precise: bool | np.ndarray = True,
) -> np.ndarray:
    """Smoothed scaled states for several right-hand sides sharing one system.

    Parameters
    ----------
    y : ndarray, shape (C, N, m)
        Observations, m: m columns (e.g. the 3 axes) per channel share the system; must be
        finite (any value where the weight is 0).
    weights : ndarray, shape (C, N)
        Observation weights, dimensionless (1 = normal, 0 = missing).
    lam : ndarray, shape (C, N - 1)
        Dimensionless smoothing of each frame interval.
    order : int
        Model order p.
    precise : bool or ndarray of bool, shape (C,)
        Use the two-step solve for stiff smoothing (below), for all channels or per channel.
        False solves in one step, which is accurate to ~cond x 1e-16 relative: enough for
        screening, not for the result. Each channel's result is the same whether it is
        solved alone or with others.

    Returns
    -------
    ndarray, shape (C, N, p, m)
        Scaled states [s, T v, T^2 a, ...] for every column.
    """
    f, omega, ftof, of, ft = _model_products(order)
    want = np.broadcast_to(np.asarray(precise, bool), lam.shape[:1])
    stiff = want & (lam.max(axis=1, initial=0.0) > LAM_WELL_CONDITIONED)
    lam1 = np.where(stiff[:, None], np.minimum(lam, LAM_WELL_CONDITIONED), lam)
    x = _solve(weights, lam1, (omega, ftof, of), _rhs(y, weights, order))
    if not stiff.any():
        return np.moveaxis(x, -1, 1)
    # The normal equations' condition grows like lam, and their rounding error like
    # condition x |solution|: solving directly at lam = 1e9 loses millimetres on a take
    # metres from the origin. Instead solve the well-conditioned lam1 problem first and then
    # only for the small difference d = x - x1: A(lam) d = -sum_k (lam_k - lam1_k) G_k^T Omega
    # G_k x1, where G_k x = x[k+1] - F x[k] is the model defect (small for a smooth x1).
    # (Channels that are not stiff get a zero right-hand side, hence exactly zero d.)
    x = np.moveaxis(x, -1, 1)
    defect = x[:, 1:] - np.matmul(f, x[:, :-1])
    e = (lam - lam1)[:, :, None, None] * np.matmul(omega, defect)
    rhs2 = np.zeros_like(x)
    rhs2[:, 1:] -= e
    rhs2[:, :-1] += np.matmul(ft, e)
    rhs2 = np.ascontiguousarray(np.moveaxis(rhs2, 1, -1))
    return x + np.moveaxis(_solve(weights, lam, (omega, ftof, of), rhs2), -1, 1)


def _solve(weights: np.ndarray, lam: np.ndarray, products: tuple, rhs: np.ndarray) -> np.ndarray:
    """Solve the normal equations for ``rhs`` (C, p, m, N) (frames last, the layout of
    :mod:`.blocktri`), the system built in that layout directly (no transposed copies)."""
    return solve_factored(factor_block_tridiagonal(*_system(weights, lam, *products)), rhs)


def _system(
    weights: np.ndarray, lam: np.ndarray, omega: np.ndarray, ftof: np.ndarray, of: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal and sub-diagonal blocks (C, p, p, N), frames last."""
    c, n = weights.shape
    order = len(omega)
    diag = np.zeros((c, order, order, n))
    diag[:, 0, 0, :] = weights
    lam_t = lam[:, None, None, :]
    diag[:, :, :, 1:] += lam_t * omega[:, :, None]
    diag[:, :, :, :-1] += lam_t * ftof[:, :, None]
    lower = np.zeros((c, order, order, n))
    lower[:, :, :, 1:] = -lam_t * of[:, :, None]
    return diag, lower


def _rhs(y: np.ndarray, weights: np.ndarray, order: int) -> np.ndarray:
    """Right-hand sides (C, p, m, N), frames last."""
    c, n, m = y.shape
    rhs = np.zeros((c, order, m, n))
    rhs[:, 0, :, :] = np.swapaxes(weights[:, :, None] * y, 1, 2)
    return rhs
