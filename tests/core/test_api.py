"""Input validation, parameters and the core's independence from Blender."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from mocap_clean.core import MIN_FRAMES, Params, clean_many, clean_positions


@pytest.mark.parametrize(
    ("positions", "fps", "match"),
    [
        (np.zeros((100, 2)), 120, r"shape \(N, 3\)"),
        (np.zeros((3, 100, 3)), 120, r"shape \(N, 3\)"),
        (np.zeros((MIN_FRAMES - 1, 3)), 120, f"at least {MIN_FRAMES} valid frames"),
        (np.full((100, 3), np.nan), 120, "all NaN"),
        (np.zeros((100, 3)), 0, "fps must be"),
        (np.zeros((100, 3)), -30, "fps must be"),
        (np.zeros((100, 3)), float("nan"), "fps must be"),
        (np.zeros((100, 3)), float("inf"), "fps must be"),
        (np.zeros((100, 3)), "120", "fps must be"),
        (np.array([[0.0, 0.0, np.inf]] * 100), 120, "inf"),
    ],
)
def test_bad_input_raises(positions, fps, match):
    with pytest.raises(ValueError, match=match):
        clean_positions(positions, fps)


def test_too_few_valid_frames_counts_nan_rows():
    y = np.zeros((40, 3))
    y[: 40 - MIN_FRAMES + 1] = np.nan
    with pytest.raises(ValueError, match=f"got {MIN_FRAMES - 1} of 40"):
        clean_positions(y, 30)


def test_clean_many_validates_shape_and_channels():
    with pytest.raises(ValueError, match=r"\(C, N, 3\)"):
        clean_many(np.zeros((100, 3)), 120)
    y = np.zeros((2, 100, 3))
    y[1] = np.nan
    with pytest.raises(ValueError, match="channel 1"):
        clean_many(y, 120)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("noise_m", -0.001),
        ("adapt_window_s", -1.0),
        ("pop_min_offset_m", float("nan")),
        ("swap_min_offset_m", -0.01),
        ("outlier_false_alarm", 0.5),
        ("velocity_limit_m_s", 0.0),
        ("wavelet", "nope"),
        ("wavelet_mode", "nope"),
        ("wavelet_levels", 0),
        ("weak_tracking", 1.5),
        ("kalman_noise_m", 0.0),
        ("method", "magic"),
    ],
)
def test_params_out_of_range_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        Params(**{field: value})


def test_params_frozen_and_replace():
    p = Params()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.noise_m = 0.001  # type: ignore[misc]
    q = dataclasses.replace(p, noise_m=0.002)
    assert q.noise_m == 0.002 and p.noise_m is None
    assert p.replace(adapt_window_s=2.0).adapt_window_s == 2.0
    with pytest.raises(ValueError, match="adapt_window_s"):
        p.replace(adapt_window_s=-2.0)


def test_fixed_noise_is_used_and_reported():
    rng = np.random.default_rng(3)
    t = np.arange(1200) / 120
    y = np.stack([t, 0 * t, 0 * t], 1) + rng.normal(0, 0.003, (1200, 3))
    r = clean_positions(y, 120, Params(noise_m=0.003))
    assert r.report.noise_mm == (3.0, 3.0, 3.0)


def test_report_fields():
    rng = np.random.default_rng(4)
    t = np.arange(2400) / 120
    y = np.stack([t, np.sin(t), 0 * t], 1) + rng.normal(0, 0.002, (2400, 3))
    y[1000:1010] += [0.1, 0.0, 0.0]
    rep = clean_positions(y, 120).report
    assert rep.frames == 2400 and rep.fps == 120.0 and rep.method == "robust"
    assert rep.frames_repaired >= 10 and (1000, 1010) in {(a, b) for a, b, _ in rep.segments}
    assert 95 < rep.largest_correction_mm < 105
    assert rep.rms_jerk_before > 10 * rep.rms_jerk_after
    d = rep.as_dict()
    assert d["jerk_reduction"] == pytest.approx(rep.rms_jerk_before / rep.rms_jerk_after)


def test_core_imports_without_blender():
    code = (
        "import sys; sys.modules['bpy'] = None; import mocap_clean, mocap_clean.core; print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "ok"
