"""Fast evaluation of linear recursions z[k+1] = A[k] z[k] + g[k] over long takes.

A Kalman filter whose gains do not depend on the data is such a recursion: the gains change
for a short transient and are constant afterwards. The transient is run step by step; the
constant part is cut into blocks of about sqrt(N) frames, each block is run from a zero state
for all blocks at once, the block-start states are chained, and each block adds the free
response of its start state. That is O(sqrt N) Python steps instead of O(N), with elementwise
numpy arithmetic only (no BLAS reductions), so results do not depend on thread count.
"""

from __future__ import annotations

import math

import numpy as np


def _matvec(a: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``a @ z`` for a (d, d) matrix and a (..., d) stack of vectors, elementwise sums."""
    d = a.shape[0]
    out = z[..., 0:1] * a[:, 0]
    for j in range(1, d):
        out = out + z[..., j : j + 1] * a[:, j]
    return out


def run_linear_recursion(
    z0: np.ndarray, a_transient: np.ndarray, a_steady: np.ndarray, g: np.ndarray
) -> np.ndarray:
    """All states of z[k+1] = A[k] z[k] + g[k].

    Parameters
    ----------
    z0 : ndarray, shape (C, d)
        Initial states of C independent channels.
    a_transient : ndarray, shape (K, d, d)
        A[k] for k < K (the gain transient).
    a_steady : ndarray, shape (d, d)
        A[k] for every k >= K.
    g : ndarray, shape (C, M, d)
        Inputs g[k] for k = 0 .. M-1.

    Returns
    -------
    ndarray, shape (C, M + 1, d)
        z[0] .. z[M].
    """
    c, m, d = g.shape
    out = np.empty((c, m + 1, d))
    out[:, 0] = z0
    k_tr = min(len(a_transient), m)
    z = z0
    for k in range(k_tr):
        z = _matvec(a_transient[k], z) + g[:, k]
        out[:, k + 1] = z
    rest = m - k_tr
    if rest == 0:
        return out
    blk = max(1, math.isqrt(rest))
    nb = -(-rest // blk)
    gp = np.zeros((c, nb * blk, d))
    gp[:, :rest] = g[:, k_tr:]
    gp = gp.reshape(c, nb, blk, d)
    # zero-start response of every block, all blocks at once
    local = np.empty((c, nb, blk, d))
    y = np.zeros((c, nb, d))
    for j in range(blk):
        y = _matvec(a_steady, y) + gp[:, :, j]
        local[:, :, j] = y
    # powers A^1 .. A^blk, each by one more multiplication (deterministic)
    powers = np.empty((blk, d, d))
    p = a_steady.copy()
    for j in range(blk):
        powers[j] = p
        p = _matmul(a_steady, p)
    a_blk = powers[-1]
    starts = np.empty((c, nb, d))
    s = z
    for b in range(nb):
        starts[:, b] = s
        s = _matvec(a_blk, s) + local[:, b, -1]
    # z at position j of block b = A^(j+1) start_b + local_bj
    free = np.zeros((c, nb, blk, d))
    for i in range(d):
        free = free + starts[:, :, None, i : i + 1] * powers[None, None, :, :, i]
    full = (free + local).reshape(c, nb * blk, d)
    out[:, k_tr + 1 :] = full[:, :rest]
    return out


def _matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = a.shape[0]
    out = a[:, 0:1] * b[0:1, :]
    for j in range(1, d):
        out = out + a[:, j : j + 1] * b[j : j + 1, :]
    return out
