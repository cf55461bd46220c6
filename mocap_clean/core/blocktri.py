"""Symmetric positive-definite block-tridiagonal solves by block cyclic reduction.

The smoother's normal equations couple each frame's state only to its neighbours' states.
Cyclic reduction eliminates every other frame at once, halving the system log2(N) times, so a
40,000-frame take costs about 16 rounds of batched 3x3 algebra instead of 40,000 Python steps.

Internally the frame axis is last ((..., b, b, n) blocks): each small-matrix product is then
a few elementwise operations on contiguous runs of frames, several times faster than
``np.matmul`` on stacks of 3x3 matrices (which pays per matrix). Every operation is
elementwise over frames and channels, so a channel solves to the same bits alone or in a
batch.
"""

from __future__ import annotations

import numpy as np

try:  # einsum's C entry, without the Python wrapper's per-call parsing (numpy 2: in _core)
    from numpy._core.multiarray import c_einsum as _c_einsum
except ImportError:  # numpy 1.x
    from numpy.core.multiarray import c_einsum as _c_einsum

#: Below this many frames einsum's one call is faster than the broadcast products (the
#: cyclic reduction's deeper levels and the short local systems are mostly call overhead);
#: above it, the broadcast products are. Both sum k = 0, 1, ... in order: the same bits.
_EINSUM_BELOW = 1024


def _mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched matrix product of (..., p, q, n) and (..., q, r, n) stacks (frames last)."""
    if a.shape[-1] < _EINSUM_BELOW:
        return _c_einsum("...ikn,...kjn->...ijn", a, b)
    out = a[..., :, 0, None, :] * b[..., None, 0, :, :]
    term = np.empty_like(out)  # one buffer for every further term (no temporary per k)
    for k in range(1, a.shape[-2]):
        np.multiply(a[..., :, k, None, :], b[..., None, k, :, :], out=term)
        out += term
    return out


def _t(a: np.ndarray) -> np.ndarray:
    """Transpose of each block of a (..., p, q, n) stack."""
    return np.swapaxes(a, -3, -2)


#: Cofactor (r, c) of a 3x3 matrix, flattened 3 r + c, is a[_P] a[_Q] - a[_S] a[_T] (entries
#: flattened alike): the products of :func:`_inv3`'s explicit formulas, in the same order.
#: (Index arrays, not lists: numpy converts a list on every call.)
_P = np.array([4, 2, 1, 5, 0, 2, 3, 1, 0], dtype=np.intp)
_Q = np.array([8, 7, 5, 6, 8, 3, 7, 6, 4], dtype=np.intp)
_S = np.array([5, 1, 2, 3, 2, 0, 4, 0, 1], dtype=np.intp)
_T = np.array([7, 8, 4, 8, 6, 5, 6, 7, 3], dtype=np.intp)
#: Below this many frames the gathered form is faster (fewer numpy calls; the cyclic
#: reduction's last levels are tiny); above it, the explicit one (no gathered copies).
_GATHER_BELOW = 512


def _inv3(a: np.ndarray) -> np.ndarray:
    """Inverses of a (..., 3, 3, n) stack of 3x3 matrices by cofactors (elementwise; the
    same bits either way)."""
    if a.shape[-1] < _GATHER_BELOW:
        flat = a.reshape(a.shape[:-3] + (9, a.shape[-1]))
        cof = flat[..., _P, :] * flat[..., _Q, :] - flat[..., _S, :] * flat[..., _T, :]
        det = flat[..., 0, :] * cof[..., 0, :] + flat[..., 1, :] * cof[..., 3, :]
        det = det + flat[..., 2, :] * cof[..., 6, :]
        return (cof / det[..., None, :]).reshape(a.shape)
    a00, a01, a02 = a[..., 0, 0, :], a[..., 0, 1, :], a[..., 0, 2, :]
    a10, a11, a12 = a[..., 1, 0, :], a[..., 1, 1, :], a[..., 1, 2, :]
    a20, a21, a22 = a[..., 2, 0, :], a[..., 2, 1, :], a[..., 2, 2, :]
    inv = np.empty_like(a)
    inv[..., 0, 0, :] = a11 * a22 - a12 * a21
    inv[..., 1, 0, :] = a12 * a20 - a10 * a22
    inv[..., 2, 0, :] = a10 * a21 - a11 * a20
    inv[..., 0, 1, :] = a02 * a21 - a01 * a22
    inv[..., 1, 1, :] = a00 * a22 - a02 * a20
    inv[..., 2, 1, :] = a01 * a20 - a00 * a21
    inv[..., 0, 2, :] = a01 * a12 - a02 * a11
    inv[..., 1, 2, :] = a02 * a10 - a00 * a12
    inv[..., 2, 2, :] = a00 * a11 - a01 * a10
    det = a00 * inv[..., 0, 0, :] + a01 * inv[..., 1, 0, :] + a02 * inv[..., 2, 0, :]
    return inv / det[..., None, None, :]


def _inverse(a: np.ndarray) -> np.ndarray:
    """Inverses of a (..., d, d, n) stack of small SPD matrices by Gauss-Jordan elimination
    (elementwise over the stack; SPD matrices need no pivoting)."""
    d = a.shape[-2]
    if d == 3:
        return _inv3(a)
    eye = np.broadcast_to(np.eye(d)[..., None], a.shape)
    aug = np.concatenate([a, eye], axis=-2).copy()  # (..., d, 2d, n)
    for k in range(d):
        aug[..., k, :, :] = aug[..., k, :, :] / aug[..., k, k : k + 1, :]
        for i in range(d):
            if i != k:
                aug[..., i, :, :] = (
                    aug[..., i, :, :] - aug[..., i, k : k + 1, :] * aug[..., k, :, :]
                )
    return aug[..., d:, :]


def factor_block_tridiagonal(diag: np.ndarray, lower: np.ndarray) -> list[tuple]:
    """Cyclic-reduction factors of the symmetric block-tridiagonal matrix A (frames last).

    Parameters
    ----------
    diag : ndarray, shape (..., b, b, n)
        Diagonal blocks A[i, i]; the whole matrix must be symmetric positive definite.
    lower : ndarray, shape (..., b, b, n)
        Sub-diagonal blocks, ``lower[..., i] = A[i, i-1]`` (``lower[..., 0]`` is ignored);
        the super-diagonal blocks are their transposes.

    Returns
    -------
    list
        One entry per reduction level, for :func:`solve_factored`.
    """
    levels = []
    while True:
        n = diag.shape[-1]
        if n == 1:
            levels.append((1, _inverse(diag[..., 0:1])))
            return levels
        n_odd = n // 2
        n_right = n - n_odd - 1  # odd rows that have a right neighbour
        # every-other-frame slices as contiguous copies first: the products below on
        # stride-2 views cost ~3.7x the same on contiguous ones (the same bits either way)
        inv_o = _inverse(np.ascontiguousarray(diag[..., 1::2]))
        l_o = np.ascontiguousarray(lower[..., 1::2])  # A[i, i-1], i odd
        lj = np.ascontiguousarray(lower[..., 2::2])  # A[j, j-1], even j >= 2 (A[i+1, i], i odd)
        xl = _mm(inv_o, l_o)  # D_i^-1 A[i, i-1]
        xu = _mm(inv_o[..., :n_right], _t(lj))  # D_i^-1 A[i, i+1]
        d_e = diag[..., 0::2].copy()
        d_e[..., 1:] -= _mm(lj, xu)
        d_e[..., :n_odd] -= _mm(_t(l_o), xl)
        l_new = np.zeros_like(d_e)
        l_new[..., 1:] = -_mm(lj, xl[..., :n_right])
        levels.append((n, inv_o, l_o, lj, xl, xu))
        diag, lower = d_e, l_new


def solve_factored(levels: list[tuple], rhs: np.ndarray) -> np.ndarray:
    """Solve A x = rhs with the factors of :func:`factor_block_tridiagonal`.

    Parameters
    ----------
    rhs : ndarray, shape (..., b, m, n)

    Returns
    -------
    ndarray, shape (..., b, m, n)
    """
    saved = []
    r = rhs
    for n, inv_o, l_o, lj, _, _ in levels[:-1]:
        n_odd = n // 2
        n_right = n - n_odd - 1
        xd = _mm(inv_o, np.ascontiguousarray(r[..., 1::2]))  # (contiguous: as above)
        r_e = r[..., 0::2].copy()
        r_e[..., 1:] -= _mm(lj, xd[..., :n_right])
        r_e[..., :n_odd] -= _mm(_t(l_o), xd)
        saved.append(xd)
        r = r_e
    x = _mm(levels[-1][1], r[..., 0:1])
    for (n, _, _, _, xl, xu), xd in zip(reversed(levels[:-1]), reversed(saved), strict=True):
        n_odd = n // 2
        n_right = n - n_odd - 1
        full = np.empty(x.shape[:-1] + (n,))
        full[..., 0::2] = x
        x_o = xd - _mm(xl, x[..., :n_odd])
        x_o[..., :n_right] -= _mm(xu, x[..., 1 : n_right + 1])
        full[..., 1::2] = x_o
        x = full
    return x


def solve_block_tridiagonal(diag: np.ndarray, lower: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve the symmetric block-tridiagonal system A x = rhs by cyclic reduction.

    Parameters
    ----------
    diag, lower : ndarray, shape (..., n, b, b)
        As :func:`factor_block_tridiagonal`, with the frame axis before the blocks.
    rhs : ndarray, shape (..., n, b, m)

    Returns
    -------
    ndarray, shape (..., n, b, m)
    """

    def frames_last(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.moveaxis(a, -3, -1))

    levels = factor_block_tridiagonal(frames_last(diag), frames_last(lower))
    return np.moveaxis(solve_factored(levels, frames_last(rhs)), -1, -3)
