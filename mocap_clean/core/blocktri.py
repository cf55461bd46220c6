"""Symmetric positive-definite block-tridiagonal solves by block cyclic reduction.

The smoother's normal equations couple each frame's state only to its neighbours' states.
Cyclic reduction eliminates every other frame at once, halving the system log2(N) times, so a
40,000-frame take costs about 16 rounds of batched 3x3 algebra instead of 40,000 Python steps.
"""

from __future__ import annotations

import numpy as np


def _mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched matrix product of (..., p, q) and (..., q, r) stacks."""
    return np.matmul(a, b)


def _t(a: np.ndarray) -> np.ndarray:
    return np.swapaxes(a, -1, -2)


def _inv3(a: np.ndarray) -> np.ndarray:
    """Inverses of a stack of 3x3 matrices by cofactors (elementwise, fast)."""
    a00, a01, a02 = a[..., 0, 0], a[..., 0, 1], a[..., 0, 2]
    a10, a11, a12 = a[..., 1, 0], a[..., 1, 1], a[..., 1, 2]
    a20, a21, a22 = a[..., 2, 0], a[..., 2, 1], a[..., 2, 2]
    inv = np.empty_like(a)
    inv[..., 0, 0] = a11 * a22 - a12 * a21
    inv[..., 1, 0] = a12 * a20 - a10 * a22
    inv[..., 2, 0] = a10 * a21 - a11 * a20
    inv[..., 0, 1] = a02 * a21 - a01 * a22
    inv[..., 1, 1] = a00 * a22 - a02 * a20
    inv[..., 2, 1] = a01 * a20 - a00 * a21
    inv[..., 0, 2] = a01 * a12 - a02 * a11
    inv[..., 1, 2] = a02 * a10 - a00 * a12
    inv[..., 2, 2] = a00 * a11 - a01 * a10
    det = a00 * inv[..., 0, 0] + a01 * inv[..., 1, 0] + a02 * inv[..., 2, 0]
    return inv / det[..., None, None]


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a stack of small SPD systems a x = b (elementwise over the stack, deterministic).

    3x3 (the default model) by cofactors; other sizes by Gauss-Jordan elimination, which
    needs no pivoting for symmetric positive-definite matrices.
    """
    if a.shape[-1] == 3:
        return _mm(_inv3(a), b)
    d = a.shape[-1]
    aug = np.concatenate([a, b], axis=-1)
    for k in range(d):
        aug[..., k, :] = aug[..., k, :] / aug[..., k, k : k + 1]
        for i in range(d):
            if i != k:
                aug[..., i, :] = aug[..., i, :] - aug[..., i, k : k + 1] * aug[..., k, :]
    return aug[..., d:]


def solve_block_tridiagonal(diag: np.ndarray, lower: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve the symmetric block-tridiagonal system A x = rhs.

    Parameters
    ----------
    diag : ndarray, shape (..., n, b, b)
        Diagonal blocks A[i, i], symmetric positive definite as a whole system.
    lower : ndarray, shape (..., n, b, b)
        Sub-diagonal blocks, ``lower[..., i] = A[i, i-1]`` (``lower[..., 0]`` is ignored);
        the super-diagonal blocks are their transposes.
    rhs : ndarray, shape (..., n, b, m)
        m right-hand sides.

    Returns
    -------
    ndarray, shape (..., n, b, m)
    """
    n = diag.shape[-3]
    if n == 1:
        return _solve(diag[..., 0, :, :], rhs[..., 0, :, :])[..., None, :, :]
    b = diag.shape[-1]
    odd = slice(1, None, 2)
    n_odd = n // 2
    n_even = n - n_odd
    d_o = diag[..., odd, :, :]
    l_o = lower[..., odd, :, :]  # A[i, i-1], i odd
    # A[i, i+1] = lower[i+1]^T, zero for the last odd row when n is even
    u_o = np.zeros_like(d_o)
    n_right = n_even - 1  # odd rows that have a right neighbour
    u_o[..., :n_right, :, :] = _t(lower[..., 2::2, :, :][..., :n_right, :, :])
    m = rhs.shape[-1]
    sol = _solve(d_o, np.concatenate([l_o, u_o, rhs[..., odd, :, :]], axis=-1))
    xl, xu, xd = sol[..., :b], sol[..., b : 2 * b], sol[..., 2 * b :]
    # reduced system on the even rows
    d_e = diag[..., 0::2, :, :].copy()
    r_e = rhs[..., 0::2, :, :].copy()
    l_new = np.zeros_like(d_e)
    # contribution of the odd row on the left (i = j-1) of even row j >= 2 ... j = 2t, t >= 1
    lj = lower[..., 2::2, :, :]  # A[j, j-1] for even j >= 2, count n_even-1
    k = n_even - 1
    d_e[..., 1:, :, :] -= _mm(lj, xu[..., :k, :, :])
    r_e[..., 1:, :, :] -= _mm(lj, xd[..., :k, :, :])
    l_new[..., 1:, :, :] = -_mm(lj, xl[..., :k, :, :])
    # contribution of the odd row on the right (i = j+1): A[j, j+1] = lower[j+1]^T
    uj = _t(l_o)  # A[j, j+1] for j = i-1, i odd: count n_odd
    d_e[..., :n_odd, :, :] -= _mm(uj, xl)
    r_e[..., :n_odd, :, :] -= _mm(uj, xd)
    x_e = solve_block_tridiagonal(d_e, l_new, r_e)
    x = np.empty(rhs.shape[:-3] + (n, b, m))
    x[..., 0::2, :, :] = x_e
    x_o = xd - _mm(xl, x_e[..., :n_odd, :, :])
    x_o[..., :n_right, :, :] -= _mm(xu[..., :n_right, :, :], x_e[..., 1 : n_right + 1, :, :])
    x[..., odd, :, :] = x_o
    return x
