"""Fast evaluation of linear recursions z[k+1] = A[k] z[k] + g[k] over long takes.

A Kalman filter whose gains do not depend on the data is such a recursion: its matrix changes
during a short transient and is constant afterwards. Both parts are cut into blocks; every
block is run from a zero state for all blocks at once, the block-start states are chained (by
a doubling prefix scan for the constant part), and each block adds the free response of its
start state. That is a few hundred Python steps instead of one per frame, with elementwise
numpy arithmetic only (no BLAS reductions), so the result does not depend on thread count or
memory layout.
"""

from __future__ import annotations

import math

import numpy as np

_STEADY_BLOCK = 64  # steps per block: few Python steps inside, few blocks to chain


def _matvec(a: np.ndarray, z: np.ndarray) -> np.ndarray:
    """a @ z for a (d, d) matrix and a stack of vectors z (..., d); elementwise sums."""
    d = a.shape[-1]
    return np.stack(
        [sum(a[i, j] * z[..., j] for j in range(1, d)) + a[i, 0] * z[..., 0] for i in range(d)],
        axis=-1,
    )


def _varying_blocks(z0: np.ndarray, a: np.ndarray, g: np.ndarray) -> np.ndarray:
    """States 1..K of the recursion with a different A[k] at every step, in blocks."""
    c, k, d = g.shape
    blk = max(1, math.isqrt(k))
    nb = -(-k // blk)
    pad = nb * blk - k
    ap = np.concatenate([a, np.broadcast_to(np.eye(d), (pad, d, d))]).reshape(nb, blk, d, d)
    gp = np.concatenate([g, np.zeros((c, pad, d))], axis=1).reshape(c, nb, blk, d)
    local = np.empty((c, nb, blk, d))
    phi = np.empty((nb, blk, d, d))  # product of the block's A up to and including step j
    y = np.zeros((c, nb, d))
    p = np.broadcast_to(np.eye(d), (nb, d, d))
    for j in range(blk):
        aj = ap[:, j]  # (nb, d, d)
        y = np.einsum("bij,cbj->cbi", aj, y) + gp[:, :, j]
        local[:, :, j] = y
        p = np.einsum("bij,bjk->bik", aj, p)
        phi[:, j] = p
    starts = np.empty((c, nb, d))
    s = z0
    for b in range(nb):
        starts[:, b] = s
        s = np.einsum("ij,cj->ci", phi[b, -1], s) + local[:, b, -1]
    local += np.einsum("bjik,cbk->cbji", phi, starts)
    return local.reshape(c, nb * blk, d)[:, :k]


def run_linear_recursion(
    z0: np.ndarray, a_transient: np.ndarray, a_steady: np.ndarray, g: np.ndarray
) -> np.ndarray:
    """All states of z[k+1] = A[k] z[k] + g[k].

    Parameters
    ----------
    z0 : ndarray, shape (C, d)
        Initial states of C independent channels.
    a_transient : ndarray, shape (K, d, d)
        A[k] for k < K.
    a_steady : ndarray, shape (d, d)
        A[k] for every k >= K.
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
    k_tr = min(len(a_transient), m)
    z = z0
    if k_tr:
        out[:, 1 : k_tr + 1] = _varying_blocks(z0, a_transient[:k_tr], g[:, :k_tr])
        z = out[:, k_tr]
    rest = m - k_tr
    if rest == 0:
        return out
    blk = min(rest, _STEADY_BLOCK)
    nb = -(-rest // blk)
    # component-major, step-major layout: every slice below is contiguous
    gp = np.zeros((d, blk * nb, c))
    gp[:, :rest] = np.transpose(g[:, k_tr:], (2, 1, 0))
    gp = gp.reshape(d, nb, blk, c).transpose(0, 2, 1, 3).copy()  # (d, blk, nb, c)
    local = np.empty_like(gp)
    coef = a_steady.tolist()  # plain floats: numpy scalar indexing in this loop is costly
    rows = range(d)
    local[:, 0] = gp[:, 0]  # from a zero state
    for j in range(1, blk):
        prev = local[:, j - 1]
        for i in rows:
            acc = gp[i, j] + coef[i][0] * prev[0]
            for q in range(1, d):
                acc += coef[i][q] * prev[q]
            local[i, j] = acc
    powers = np.empty((blk, d, d))  # A^1 .. A^blk, one more multiplication each
    p = a_steady.copy()
    for j in range(blk):
        powers[j] = p
        p = _matvec(a_steady, p.T).T
    # block starts: s[b+1] = A^blk s[b] + local_end[b], a recursion over blocks, evaluated by
    # doubling (log2(nb) vectorised steps) as a prefix scan
    e = np.concatenate([z.T[:, None, :], local[:, -1, :-1]], axis=1)  # (d, nb, c)
    bpow = powers[-1].copy()
    shift = 1
    while shift < nb:
        moved = np.stack([sum(bpow[i, q] * e[q, :-shift] for q in range(d)) for i in rows])
        e[:, shift:] = e[:, shift:] + moved
        bpow = bpow @ bpow
        shift *= 2
    starts = e
    # state j of block b = A^(j+1) start_b + local_bj
    for i in range(d):
        for q in range(d):
            local[i] += powers[:, i, q, None, None] * starts[q][None]
    full = local.transpose(0, 2, 1, 3).reshape(d, nb * blk, c)[:, :rest]
    out[:, k_tr + 1 :] = np.transpose(full, (2, 1, 0))
    return out
