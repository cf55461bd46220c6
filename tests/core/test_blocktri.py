"""Block-tridiagonal cyclic reduction against a dense solve (numpy.linalg.solve)."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_clean.core.blocktri import solve_block_tridiagonal


def random_system(rng, c: int, n: int, b: int, m: int):
    """An SPD block-tridiagonal system: (diag, lower, rhs, dense A (c, nb, nb))."""
    lower = rng.normal(size=(c, n, b, b))
    lower[:, 0] = 0.0
    dense = np.zeros((c, n * b, n * b))
    for i in range(1, n):
        dense[:, i * b : (i + 1) * b, (i - 1) * b : i * b] = lower[:, i]
        dense[:, (i - 1) * b : i * b, i * b : (i + 1) * b] = np.swapaxes(lower[:, i], -1, -2)
    # diagonally dominant blocks make the whole matrix SPD
    g = rng.normal(size=(c, n, b, b))
    diag = g @ np.swapaxes(g, -1, -2) + (4.0 * b + 1.0) * np.eye(b)
    for i in range(n):
        dense[:, i * b : (i + 1) * b, i * b : (i + 1) * b] = diag[:, i]
    rhs = rng.normal(size=(c, n, b, m))
    return diag, lower, rhs, dense


@pytest.mark.parametrize(("n", "b"), [(1, 3), (2, 3), (7, 3), (64, 3), (33, 4), (10, 2)])
def test_matches_a_dense_solve(rng, n, b):
    diag, lower, rhs, dense = random_system(rng, 2, n, b, 3)
    x = solve_block_tridiagonal(diag, lower, rhs)
    ref = np.linalg.solve(dense, rhs.reshape(2, n * b, 3)).reshape(2, n, b, 3)
    assert x.shape == rhs.shape
    assert np.abs(x - ref).max() < 1e-10 * max(1.0, np.abs(ref).max())


def test_a_channel_solves_to_the_same_bits_alone_or_batched(rng):
    diag, lower, rhs, _ = random_system(rng, 3, 101, 3, 3)
    batched = solve_block_tridiagonal(diag, lower, rhs)
    for c in range(3):
        alone = solve_block_tridiagonal(diag[c : c + 1], lower[c : c + 1], rhs[c : c + 1])
        assert np.array_equal(alone[0], batched[c])


@pytest.mark.parametrize(("n", "b"), [(5, 3), (700, 3), (1500, 3), (40, 4)])
def test_the_einsum_product_gives_the_broadcast_products_bits(rng, n, b, monkeypatch):
    """Short stacks take einsum's product (one call), long ones the broadcast products; both
    sum in the same order, so a system solves to the same bits whichever way it goes."""
    from mocap_clean.core import blocktri

    a, c = rng.normal(size=(2, b, b, n)), rng.normal(size=(2, b, 2, n))
    monkeypatch.setattr(blocktri, "_EINSUM_BELOW", 0)  # never einsum
    broadcast = blocktri._mm(a, c)
    ref = np.einsum("...ikn,...kjn->...ijn", a, c)  # the reference product
    assert np.abs(broadcast - ref).max() < 1e-12 * np.abs(ref).max()
    diag, lower, rhs, _ = random_system(rng, 2, n, b, 3)
    x_broadcast = solve_block_tridiagonal(diag, lower, rhs)
    monkeypatch.setattr(blocktri, "_EINSUM_BELOW", 10**9)  # always einsum
    assert np.array_equal(blocktri._mm(a, c), broadcast)
    assert np.array_equal(solve_block_tridiagonal(diag, lower, rhs), x_broadcast)
