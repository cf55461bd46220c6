"""Fast evaluation of linear recursions z[k+1] = A[k] z[k] + g[k] over long takes.

A Kalman filter whose gains do not depend on the data is such a recursion. The M steps are
cut into about sqrt(M) blocks of about sqrt(M) steps: every block is run from a zero state for
all blocks at once (with each block's own matrices), the block-start states are chained block
by block, and each block adds the free response of its start state. That is O(sqrt M) Python
steps instead of O(M), with elementwise numpy arithmetic only (no BLAS reductions), so the
result does not depend on thread count or memory layout.
"""

from __future__ import annotations

import math

import numpy as np


def _matvec(a: np.ndarray, z: np.ndarray) -> np.ndarray:
    """a @ z for stacks: a (..., d, d) broadcast against z (..., d); elementwise sums."""
    d = a.shape[-1]
    out = a[..., :, 0] * z[..., None, 0]
    for j in range(1, d):
        out = out + a[..., :, j] * z[..., None, j]
    return out


def _matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for stacks of (d, d) matrices; elementwise sums."""
    d = a.shape[-1]
    out = a[..., :, 0, None] * b[..., None, 0, :]
    for j in range(1, d):
        out = out + a[..., :, j, None] * b[..., None, j, :]
    return out


def run_linear_recursion(z0: np.ndarray, a: np.ndarray, g: np.ndarray) -> np.ndarray:
    """All states of z[k+1] = A[k] z[k] + g[k].

    Parameters
    ----------
    z0 : ndarray, shape (C, d)
        Initial states of C independent channels.
    a : ndarray, shape (M, d, d)
        A[k], shared by all channels.
    g : ndarray, shape (C, M, d)
        Inputs g[k].

    Returns
    -------
    ndarray, shape (C, M + 1, d)
        z[0] .. z[M].
    """
    c, m, d = g.shape
    out = np.empty((c, m + 1, d))
    out[:, 0] = z0
    if m == 0:
        return out
    blk = max(1, math.isqrt(m))
    nb = -(-m // blk)
    pad = nb * blk - m
    ap = np.concatenate([a, np.broadcast_to(np.eye(d), (pad, d, d))]).reshape(nb, blk, d, d)
    gp = np.concatenate([g, np.zeros((c, pad, d))], axis=1).reshape(c, nb, blk, d)
    # zero-start response of every block and the block's transition products, all blocks at once
    local = np.empty((c, nb, blk, d))
    phi = np.empty((nb, blk, d, d))
    y = np.zeros((c, nb, d))
    p = np.broadcast_to(np.eye(d), (nb, d, d))
    for j in range(blk):
        y = _matvec(ap[None, :, j], y) + gp[:, :, j]
        local[:, :, j] = y
        p = _matmul(ap[:, j], p)
        phi[:, j] = p
    # chain the block starts
    starts = np.empty((c, nb, d))
    s = z0
    for b in range(nb):
        starts[:, b] = s
        s = _matvec(phi[b, -1], s) + local[:, b, -1]
    full = _matvec(phi[None], starts[:, :, None, :]) + local
    out[:, 1:] = full.reshape(c, nb * blk, d)[:, :m]
    return out
