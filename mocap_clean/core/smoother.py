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

from . import memo as _memo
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


class LastSolve:
    """The states of the last :func:`smooth` call of one clean, keyed by its inputs' bytes,
    so a call that repeats it exactly costs no solve.

    Why: a clean's final precise solve (robust.robust_clean) often repeats its last
    detection round's precise solve on the same observations, weights and smoothing (31 of
    the 208 full-length solves of bench/body_speed.py's take; the only repeats there: no
    factorisation recurs otherwise, a cache of them found none). The same bits (the stored
    states); one set of states kept, so the memory stays one solve's output.
    """

    def __init__(self) -> None:
        self._last: tuple[bytes, np.ndarray] | None = None
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(*arrays: np.ndarray) -> bytes:
        """The arrays' shapes and float64 bytes themselves (one key is kept: comparing them
        costs a tenth of hashing them)."""
        parts = [repr([a.shape for a in arrays]).encode()]
        parts += [np.ascontiguousarray(a, dtype=np.float64).tobytes() for a in arrays]
        return b"|".join(parts)


#: Largest smoothing solved in one step; stiffer ones get a correction step (see smooth).
LAM_WELL_CONDITIONED = 10.0


def smooth(
    y: np.ndarray,
    weights: np.ndarray,
    lam: np.ndarray,
    order: int = ORDER,
    precise: bool | np.ndarray = True,
    memo: LastSolve | None = None,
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
        Use the two-step solve for stiff smoothing (a first guess from the data, then the
        solve for the difference: below), for all channels or per channel.
        False solves in one step, which is accurate to ~cond x 1e-16 relative: enough for
        screening, not for the result. Each channel's result is the same whether it is
        solved alone or with others.
    memo : LastSolve, optional
        The states of the call before, returned (a copy) when this call repeats it: the same
        result to the bit. None solves every call anew.

    Returns
    -------
    ndarray, shape (C, N, p, m)
        Scaled states [s, T v, T^2 a, ...] for every column.
    """
    f, omega, ftof, of, ft = _model_products(order)
    want = np.broadcast_to(np.asarray(precise, bool), lam.shape[:1])
    if memo is not None:
        # the final solve of a clean often repeats its last detection round's (precise, on
        # the same data): the same states, as a copy (callers may write to theirs)
        key = memo.key(y, weights, lam, want, f)
        if memo._last is not None and memo._last[0] == key:
            memo.hits += 1
            return memo._last[1].copy()
        memo.misses += 1
        states = _kept_states(y, weights, lam, want, order)
        memo._last = (key, states.copy())
        return states
    return _kept_states(y, weights, lam, want, order)


def _kept_states(
    y: np.ndarray, weights: np.ndarray, lam: np.ndarray, want: np.ndarray, order: int
) -> np.ndarray:
    """:func:`_states`, or its stored result for the same inputs in an active
    :class:`.memo.Memo` (a redo with another Min Pop solves only what the change reaches)."""
    return _memo.cached(
        "smooth", lambda: _states(y, weights, lam, want, order), y, weights, lam, want, order
    )


def _states(
    y: np.ndarray,
    weights: np.ndarray,
    lam: np.ndarray,
    want: np.ndarray,
    order: int,
) -> np.ndarray:
    """:func:`smooth`'s solve (``want``: its ``precise`` per channel)."""
    f, omega, ftof, of, ft = _model_products(order)
    stiff = want & (lam.max(axis=1, initial=0.0) > LAM_WELL_CONDITIONED)
    levels = factor_block_tridiagonal(*_system(weights, lam, omega, ftof, of))
    if stiff.all():
        x = np.zeros(y.shape[:2] + (order,) + y.shape[2:])
    else:
        x = np.moveaxis(solve_factored(levels, _rhs(y, weights, order)), -1, 1)
    if not stiff.any():
        return x
    # The normal equations' condition grows like lam, and the one-step solve's rounding error
    # like condition x |solution|: at lam = 1e9 it loses millimetres on a take metres from
    # the origin. Instead: a first guess x1 close to the answer and the solve only for the
    # small difference d = x - x1, A d = b - A x1, the residual computed in the model-defect
    # form (G_k x = x[k+1] - F x[k]: no large cancelling terms), whose rounding error is then
    # cond x eps x |d|. x1 is the observations themselves with their derivatives by finite
    # differences (gaps: linear interpolation): |d| is of the noise's size, as it was with
    # the former x1, a solve at lam <= 10 (a second factorisation per solve, 40% of a
    # precise solve's cost, for the same accuracy: tests/core/test_smoother_memo.py).
    # Channels that are not stiff get a zero residual: exactly their one-step solve.
    x[stiff] = _data_states(y[stiff], weights[stiff], order)
    r = _residual(x, y, weights, lam, f, omega, ft)
    r[~stiff] = 0.0
    return x + np.moveaxis(
        solve_factored(levels, np.ascontiguousarray(np.moveaxis(r, 1, -1))), -1, 1
    )


def _data_states(y: np.ndarray, weights: np.ndarray, order: int) -> np.ndarray:
    """States (C, N, p, m) read off the observations (C, N, m): the position (frames of weight
    0 linearly interpolated) and its scaled derivatives [T s', T^2 s'', ...] by repeated
    second-order finite differences (exact for a quadratic)."""
    c, n, m = y.shape
    x = np.zeros((c, n, order, m))
    frames = np.arange(n)
    for ci in range(c):
        good = weights[ci] > 0
        col = y[ci].copy()
        if not good.all() and good.any():
            for j in range(m):
                col[:, j] = np.interp(frames, frames[good], y[ci, good, j])
        for k in range(order):
            x[ci, :, k, :] = col
            if k + 1 < order:
                col = np.gradient(col, axis=0, edge_order=2) if n > 2 else np.zeros_like(col)
    return x


def _residual(
    x: np.ndarray,
    y: np.ndarray,
    weights: np.ndarray,
    lam: np.ndarray,
    f: np.ndarray,
    omega: np.ndarray,
    ft: np.ndarray,
) -> np.ndarray:
    """b - A x of the normal equations for states ``x`` (C, N, p, m) (frames second), in the
    model-defect form: w (y - s) on the position row, minus G^T (lam Omega G x)."""
    e = lam[:, :, None, None] * np.matmul(omega, x[:, 1:] - np.matmul(f, x[:, :-1]))
    r = np.zeros_like(x)
    r[:, :, 0, :] = weights[:, :, None] * (y - x[:, :, 0, :])
    r[:, 1:] -= e
    r[:, :-1] += np.matmul(ft, e)
    return r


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
