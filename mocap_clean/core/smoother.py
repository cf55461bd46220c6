"""Fixed-interval (zero-lag) smoother for a constant-acceleration motion model.

Model, per axis: the state u = [s, T v, T^2 a] (position, velocity and acceleration scaled to
metres so the algebra is well conditioned at any fps) follows u[k+1] = F u[k] + jerk noise of
covariance (R / lam[k]) Qn, and s[k] is observed with white noise of variance R / w[k]. The
dimensionless lam = R / (q T^5) sets the smoothing (q: jerk spectral density, m^2/s^5). The
maximum a-posteriori track (equal to the Rauch-Tung-Striebel smoother) minimises

    sum_k w[k] (y[k] - s[k])^2 + sum_k lam[k] (u[k+1] - F u[k])^T Qn^-1 (u[k+1] - F u[k])

whose normal equations are block tridiagonal (3x3 blocks), solved by cyclic reduction.
A weight of 0 is a missing frame, bridged by the model.
"""

from __future__ import annotations

import numpy as np

from .blocktri import solve_block_tridiagonal

F = np.array([[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
#: Covariance of one frame's white-jerk increment of u, in units of q T^5.
QN = np.array([[1 / 20, 1 / 8, 1 / 6], [1 / 8, 1 / 3, 1 / 2], [1 / 6, 1 / 2, 1.0]])
OMEGA = np.linalg.inv(QN)
_FT_OMEGA_F = F.T @ OMEGA @ F
_OMEGA_F = OMEGA @ F


def smooth(y: np.ndarray, weights: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Smoothed scaled states for several right-hand sides sharing one system.

    Parameters
    ----------
    y : ndarray, shape (C, N, m)
        Observations, m: m columns (e.g. the 3 axes) per channel share the system.
    weights : ndarray, shape (C, N)
        Observation weights, dimensionless (1 = normal, 0 = missing).
    lam : ndarray, shape (C, N - 1)
        Dimensionless smoothing R / (q T^5) of each frame interval.

    Returns
    -------
    ndarray, shape (C, N, 3, m)
        Scaled states [s, T v, T^2 a] for every column.
    """
    c, n, m = y.shape
    diag = np.zeros((c, n, 3, 3))
    diag[:, :, 0, 0] = weights
    diag[:, 1:] += lam[:, :, None, None] * OMEGA
    diag[:, :-1] += lam[:, :, None, None] * _FT_OMEGA_F
    lower = np.zeros((c, n, 3, 3))
    lower[:, 1:] = -lam[:, :, None, None] * _OMEGA_F
    rhs = np.zeros((c, n, 3, m))
    rhs[:, :, 0, :] = weights[:, :, None] * y
    return solve_block_tridiagonal(diag, lower, rhs)
