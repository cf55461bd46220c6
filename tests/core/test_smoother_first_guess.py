"""The stiff solve's first guess (issue 17 §1, round two): the smoother's precise solve now
starts from the observations (their derivatives by finite differences) instead of a solve at
lam <= 10, one factorisation per solve instead of two. Against the former two-step solve
(reimplemented here from the block-tridiagonal primitives, as it was) and a reference refined
three steps further: it is as accurate, far more so than the one-step solve, and Whole Body's
result on the two corrupted sample takes moves by under 1e-3 degrees and 1e-3 mm."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_clean.core import outliers, robust
from mocap_clean.core.blocktri import factor_block_tridiagonal, solve_factored
from mocap_clean.core.smoother import LAM_WELL_CONDITIONED, _model_products, _system, smooth


def _solve(w, lam, rhs_frames_second):
    f, omega, ftof, of, _ = _model_products(3)
    levels = factor_block_tridiagonal(*_system(w, lam, omega, ftof, of))
    rhs = np.ascontiguousarray(np.moveaxis(rhs_frames_second, 1, -1))
    return np.moveaxis(solve_factored(levels, rhs), -1, 1)


def _residual(x, y, w, lam):
    """b - A x in the defect form, written out here on its own."""
    f, omega, _, _, ft = _model_products(3)
    e = lam[:, :, None, None] * np.matmul(omega, x[:, 1:] - np.matmul(f, x[:, :-1]))
    r = np.zeros_like(x)
    r[:, :, 0, :] = w[:, :, None] * (y - x[:, :, 0, :])
    r[:, 1:] -= e
    r[:, :-1] += np.matmul(ft, e)
    return r


def former_smooth(y, w, lam, order=3, precise=True, memo=None):
    """The precise solve as it was: the lam1 = min(lam, 10) problem, then the difference."""
    assert order == 3
    c, n, m = y.shape
    want = np.broadcast_to(np.asarray(precise, bool), lam.shape[:1])
    stiff = want & (lam.max(axis=1, initial=0.0) > LAM_WELL_CONDITIONED)
    lam1 = np.where(stiff[:, None], np.minimum(lam, LAM_WELL_CONDITIONED), lam)
    b = np.zeros((c, n, 3, m))
    b[:, :, 0, :] = w[:, :, None] * y
    x = _solve(w, lam1, b)
    if not stiff.any():
        return x
    # its right-hand side: -sum (lam - lam1) G^T Omega G x1 (= b - A x1 as A(lam1) x1 = b)
    f, omega, _, _, ft = _model_products(3)
    e = (lam - lam1)[:, :, None, None] * np.matmul(omega, x[:, 1:] - np.matmul(f, x[:, :-1]))
    r = np.zeros_like(x)
    r[:, 1:] -= e
    r[:, :-1] += np.matmul(ft, e)
    return x + _solve(w, lam, r)


def noisy_track(rng, offset_m: float, n: int = 3000):
    t = np.arange(n) / 120.0
    truth = offset_m + np.stack([np.sin(t), 0.3 * np.cos(0.7 * t), 0.02 * t**2], 1)
    y = truth + rng.normal(0, 2e-3, truth.shape)
    w = np.ones((1, n))
    w[0, n // 3 : n // 3 + 30] = 0.0  # a bridged gap
    w[0, 2 * n // 3] = 0.0
    return y[None], w


@pytest.mark.parametrize("offset_m", [0.0, 50.0])
@pytest.mark.parametrize("lam_value", [1e3, 1e5, 1e7, 1e9, 1e11])
def test_as_accurate_as_the_two_step_solve(rng, offset_m, lam_value):
    y, w = noisy_track(rng, offset_m)
    lam = np.full((1, y.shape[1] - 1), lam_value)
    lam[0, 500:700] *= 0.01  # a stretch of lighter smoothing
    former = former_smooth(y, w, lam)
    ref = former.copy()
    for _ in range(3):  # refined until it no longer changes
        ref = ref + _solve(w, lam, _residual(ref, y, w, lam))
    new = smooth(y, w, lam)
    err_new = np.abs(new[:, :, 0] - ref[:, :, 0]).max()
    err_former = np.abs(former[:, :, 0] - ref[:, :, 0]).max()
    err_one_step = np.abs(smooth(y, w, lam, precise=False)[:, :, 0] - ref[:, :, 0]).max()
    assert err_new <= 2.0 * err_former + 1e-9
    # (at lam 1e11 on a noisy take both are 0.1-0.2 mm from converged; the one-step 100x that)
    assert err_new < 5e-4
    if lam_value >= 1e7:
        assert err_one_step > 10.0 * err_new


def test_a_quadratic_far_from_the_origin_is_kept_exactly(rng):
    """Constant acceleration is the model's own motion: no smoothing moves it (to within
    1e-3 mm at lam 1e11, 50 m from the origin; the former solve: 4e-7 m; the one-step: 0.8 m)."""
    n = 2000
    t = np.arange(n) / 120.0
    quad = 50.0 + np.stack([0.3 * t - 0.05 * t**2, -0.2 * t, 1.0 + 0.02 * t**2], 1)
    w = np.ones((1, n))
    w[0, 700:720] = 0.0
    lam = np.full((1, n - 1), 1e11)
    assert np.abs(smooth(quad[None], w, lam)[0, :, 0, :] - quad).max() < 1e-6
    assert np.abs(smooth(quad[None], w, lam, precise=False)[0, :, 0, :] - quad).max() > 1e-3


def test_mixed_batches_solve_each_channel_as_alone(rng):
    y, w = noisy_track(rng, 3.0, 800)
    y = np.concatenate([y, y[:, ::-1] + 1.0])
    w = np.concatenate([w, w])
    lam = np.stack([np.full(799, 1e8), np.full(799, 5.0)])  # one stiff, one not
    both = smooth(y, w, lam)
    for c in range(2):
        assert np.array_equal(smooth(y[c : c + 1], w[c : c + 1], lam[c : c + 1])[0], both[c])


def test_whole_body_moves_by_a_rounding_error_only(monkeypatch):
    from mocap_clean.core import clean_many
    from mocap_clean.take.body import clean_rotation_track

    from .test_whole_body_identity import corrupted_take

    def clean(name):
        tracks, hip, fps = corrupted_take(name)
        return [clean_rotation_track(v, m, fps) for v, m in tracks], clean_many(hip[None], fps)

    for name in ("05_20-mb", "eyesjapan_sample"):
        rot_new, hip_new = clean(name)
        with monkeypatch.context() as mp:
            mp.setattr(robust, "smooth", former_smooth)
            mp.setattr(outliers, "smooth", former_smooth)
            rot_old, hip_old = clean(name)
        for a, b in zip(rot_new, rot_old, strict=True):
            assert np.degrees(np.abs(a.rotations - b.rotations).max()) < 1e-3
            assert np.array_equal(a.repaired, b.repaired)
            assert a.report.segments == b.report.segments
        assert np.abs(hip_new.position - hip_old.position).max() < 1e-6  # m: 1e-3 mm
        assert np.array_equal(hip_new.repaired, hip_old.repaired)
