"""The default on takes as animators have them: never damage a take (issue 8).

Holds, keyed and stepped curves, reference poses on the end frames, duplicated frames, the
safety net, low frame rates on real takes; and the segment statistics against a dense
reference built from the smoother's own hat matrix.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocap_clean.core import Params, clean_positions
from mocap_clean.core.duplicates import quintic_fill, repeat_pattern
from mocap_clean.core.outliers import segment_gram, step_responses
from mocap_clean.core.robust import SAFETY_MIN_M, SAFETY_SIGMAS
from mocap_clean.core.smoother import smooth
from mocap_clean.take.bvh import read_bvh
from mocap_clean.take.units import UNIT_METRES
from tests.conftest import walk

SAMPLES = Path(__file__).resolve().parents[2] / "sample_bvh"
MM = 1e-3


def real_hip(name: str, unit: str = "CMU") -> tuple[np.ndarray, float]:
    b = read_bvh(SAMPLES / f"{name}.bvh")
    return b.data[:, b.root_position_columns()] * UNIT_METRES[unit], float(round(b.fps))


def max_mm(a, b) -> float:
    return float(np.linalg.norm(a - b, axis=1).max()) / MM


def with_holds(y: np.ndarray, frames: int) -> np.ndarray:
    return np.concatenate([np.repeat(y[:1], frames, 0), y, np.repeat(y[-1:], frames, 0)])


# --------------------------------------------------------------------------- no damage
@pytest.mark.parametrize("hold_s", [0.25, 1.0, 2.0])
def test_exact_take_with_holds_at_both_ends_comes_back_unchanged(hold_s):
    """Keyed or already cleaned data: no measurable noise, so nothing to smooth, and the
    holds are poses, not dropouts (they moved by 16-575 mm, 6.8 m through the CLI)."""
    truth, _ = walk(120, 6.0)
    y = with_holds(truth, int(hold_s * 120))
    r = clean_positions(y, 120)
    assert max_mm(r.position, y) < 0.05
    assert not r.repaired.any()
    assert any("no measurable noise" in n for n in r.report.notes)


def test_noisy_take_keeps_holds_at_its_ends(rng):
    """A performer waiting for the cue in a captured take: the holds are kept, not filled."""
    truth, _ = walk(120, 6.0)
    noisy = truth + rng.normal(0, 0.002, truth.shape)
    y = with_holds(noisy, 120)
    r = clean_positions(y, 120)
    assert not r.repaired[:120].any() and not r.repaired[-120:].any()
    # the held pose stays where it was held (within the noise, never extrapolated)
    assert max_mm(r.position[:120], y[:120]) < 10
    assert max_mm(r.position[-120:], y[-120:]) < 10


@pytest.mark.parametrize(
    "curve",
    [
        lambda t: np.clip((t - 0.5) / 2.0, 0, 1),  # hold 0.5 s, ramp 1 m over 2 s, hold 0.5 s
        lambda t: np.where(t < 1.5, 0.0, 0.3),  # a stepped (constant) key of 0.3 m
    ],
    ids=["ramp", "step"],
)
def test_keyed_root_is_not_bent(curve):
    t = np.arange(90) / 30.0
    x = curve(t)
    y = np.stack([x, 0.1 + 0 * t, 1.0 + 0 * t], axis=1)
    r = clean_positions(y, 30.0)
    assert max_mm(r.position, y) < 0.05  # it ended 250 mm past its key, the step smeared 154


def test_cleaned_take_cleaned_again_changes_nothing(rng):
    truth, _ = walk(120, 20)
    once = clean_positions(truth + rng.normal(0, 0.004, truth.shape), 120).position
    twice = clean_positions(once, 120).position
    assert max_mm(twice, once) < 0.05


def test_interior_dropout_hold_in_a_noisy_take_is_still_bridged(rng):
    truth, _ = walk(120, 10)
    y = truth + rng.normal(0, 0.003, truth.shape)
    y[500:524] = y[499]  # the marker was lost for 0.2 s while walking
    r = clean_positions(y, 120)
    assert r.repaired[500:524].all()
    assert max_mm(r.position[500:524], truth[500:524]) < 12  # raw: up to 0.2 s x 1.3 m/s
    assert max_mm(y[500:524], truth[500:524]) > 200


def test_hold_in_a_noise_free_take_is_a_pose():
    truth, _ = walk(120, 10)
    y = truth.copy()
    y[500:524] = y[499]
    r = clean_positions(y, 120)
    assert max_mm(r.position, y) < 0.05 and not r.repaired.any()


def test_fast_run_with_a_repeated_second_frame_runs_from_the_start(rng):
    """Frame 2 repeats frame 1 (a dropout fill) in a 3.5 m/s run: not an ease-in from 2 m/s."""
    t = np.arange(600) / 120.0
    truth = np.stack([3.5 * t, 0.02 * np.sin(6 * t), 0.95 + 0 * t], axis=1)
    y = truth + rng.normal(0, 0.001, truth.shape)
    y[2] = y[1]
    r = clean_positions(y, 120)
    assert np.abs(r.velocity[1:10, 0] - 3.5).max() < 0.3


# --------------------------------------------------------------------------- end frames
@pytest.mark.parametrize("decim", [1, 4])
@pytest.mark.parametrize("offset_m", [0.03, 0.3])
@pytest.mark.parametrize("end", [0, -1])
def test_reference_pose_on_an_end_frame_is_repaired_not_the_anchor(decim, offset_m, end):
    """A rest pose on frame 0 (or a repeated pose on the last): that frame is repaired and
    its neighbours stay on the motion (they were pulled toward it by up to 49 mm)."""
    hip, fps = real_hip("05_20-mb")
    q = hip[::decim]
    y = q.copy()
    y[end] += offset_m * np.array([0.6, 0.64, -0.48])
    r = clean_positions(y, fps / decim)
    assert r.repaired[end]
    near = slice(1, 6) if end == 0 else slice(-6, -1)
    assert max_mm(r.position[near], q[near]) < 3.0
    assert max_mm(r.position[end : end + 1 or None], q[end : end + 1 or None]) < 10


# --------------------------------------------------------------------------- safety net
def test_safety_net_keeps_raw_frames_and_says_so(rng):
    """A permanent 0.3 m step (a marker re-attached: longer than any swap searched) cannot be
    repaired; the smoother would round it off by far more than the noise allows. Outside
    repaired frames the result stays within max(8 sigma, 30 mm) of the raw take."""
    truth, _ = walk(120, 12)
    y = truth + rng.normal(0, 0.001, truth.shape)
    y[700:] += np.array([0.3, 0.0, 0.0])
    r = clean_positions(y, 120, Params(outlier_max_segment_s=0.5))
    bound = max(SAFETY_SIGMAS * max(r.report.noise_mm) * MM, SAFETY_MIN_M)
    free = ~r.repaired
    dev = np.linalg.norm(r.position - y, axis=1)[free]
    assert dev.max() <= bound * 1.05
    assert r.report.frames_kept_raw > 0
    assert any("kept raw" in w for w in r.report.warnings)


def test_large_correction_is_warned_about(rng):
    truth, _ = walk(120, 10)
    y = truth + rng.normal(0, 0.002, truth.shape)
    y[600] += np.array([0.0, 0.12, 0.0])
    r = clean_positions(y, 120)
    assert r.repaired[600]
    assert any("largest correction" in w and "frame 600" in w for w in r.report.warnings)
    calm = clean_positions(truth + rng.normal(0, 0.002, truth.shape), 120)
    assert not any("largest correction" in w for w in calm.report.warnings)


def test_missing_ends_are_not_extrapolated_past_the_bridge_limit(rng):
    truth, _ = walk(120, 10)
    y = truth + rng.normal(0, 0.002, truth.shape)
    y[:240] = np.nan  # 2 s missing at the start
    r = clean_positions(y, 120)
    reach = int(Params().bridge_max_s * 120)
    held = r.position[: 240 - reach]
    assert np.ptp(held, axis=0).max() == 0.0  # held at rest, not a 2 s guess of motion
    assert np.all(r.velocity[: 240 - reach] == 0.0)
    assert any("longer than bridge_max_s" in w for w in r.report.warnings)


# --------------------------------------------------------------------------- duplicates
def test_duplicated_frames_are_cleaned_at_their_true_rate(rng):
    """60 Hz doubled to 120 Hz: no false segments, and the samples come out at <= 0.4x the
    raw error (they came out at 0.6-1.7x, with 9-50 false segments)."""
    truth, _ = walk(120, 60)
    samples = truth[::2] + rng.normal(0, 0.003, truth[::2].shape)
    y = np.repeat(samples, 2, axis=0)
    r = clean_positions(y, 120)
    assert r.report.segments == ()
    e = np.linalg.norm(r.position - truth, axis=1)
    raw = np.linalg.norm(y - truth, axis=1)
    assert np.sqrt(np.mean(e[::2] ** 2)) <= 0.4 * np.sqrt(np.mean(raw[::2] ** 2))
    # the frames between the samples are filled smoothly, as good as the samples
    assert np.sqrt(np.mean(e[1::2] ** 2)) <= 1.2 * np.sqrt(np.mean(e[::2] ** 2))
    assert any("held for 2 frames" in n for n in r.report.notes)


def test_repeat_pattern_needs_a_regular_pattern(rng):
    y = np.repeat(rng.normal(size=(100, 3)), 3, axis=0)[1:]  # phase: first run shorter
    pat = repeat_pattern(y, np.ones(len(y), bool))
    assert pat.k == 3 and pat.phase == 2 and pat.grid[0] == -1 and pat.source[0] == 0
    irregular = np.repeat(rng.normal(size=(100, 3)), rng.integers(1, 4, 100), axis=0)
    assert repeat_pattern(irregular, np.ones(len(irregular), bool)) is None
    assert repeat_pattern(rng.normal(size=(300, 3)), np.ones(300, bool)) is None


def test_quintic_fill_reproduces_a_quintic():
    """Between known states the fill is the quintic through them: exact for any quintic."""
    fps, k = 120.0, 4
    c = np.array([[0.3, -1.0, 0.5], [1.2, 0.4, -0.3], [-2.0, 0.7, 0.1], [0.9, -0.6, 0.2],
                  [-0.5, 0.3, 0.4], [0.2, -0.1, -0.3]])  # fmt: skip
    t = np.arange(400) / fps
    pattern = repeat_pattern(
        np.repeat(np.arange(100.0)[:, None] * [1, 2, 3], k, 0), np.ones(400, bool)
    )
    ts = pattern.grid / fps
    powers = np.arange(6)

    def poly(tt, d):  # d-th derivative of sum_p c_p t^p, (len(tt), 3)
        coef = np.array([np.prod(np.arange(p - d + 1, p + 1)) if p >= d else 0.0 for p in powers])
        return (tt[:, None] ** np.maximum(powers - d, 0) * coef) @ c

    p, v, a = quintic_fill(pattern, 400, fps, poly(ts, 0), poly(ts, 1), poly(ts, 2))
    inside = t <= ts[-1]
    assert np.abs(p - poly(t, 0))[inside].max() < 1e-9
    assert np.abs(v - poly(t, 1))[inside].max() < 1e-7
    assert np.abs(a - poly(t, 2))[inside].max() < 1e-5


# --------------------------------------------------------------------------- low frame rates
@pytest.mark.parametrize(
    ("name", "unit", "decim"), [("131_03", "CMU", 4), ("eyesjapan_sample", "INCH", 1)]
)
def test_real_30fps_take_with_swaps_and_pops(name, unit, decim):
    """The standard corruption at 30 fps: RMSE <= 8 mm and no swap left (99.9th pct <= 60)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    from synth import corrupt

    hip, fps = real_hip(name, unit)
    q = hip[::decim]
    f = fps / decim
    for seed in (5000, 5001, 5002):
        y, _ = corrupt(q, f, np.random.default_rng(seed), 0.0052, 12, 18, 0)
        e = np.linalg.norm(clean_positions(y, f).position - q, axis=1) / MM
        assert np.sqrt(np.mean(e**2)) <= 8.0, seed
        assert np.percentile(e, 99.9) <= 60.0, seed


# --------------------------------------------------------------------------- segment tests
def test_segment_statistics_match_the_dense_hat_matrix(rng):
    """g = e^T W (I - S) e and the Gram of several segments from one local solve per edge,
    against the hat matrix S built column by column from the smoother itself."""
    n = 120
    w = np.ones(n)
    w[[30, 31, 77]] = 0.0  # missing frames too
    lam = np.exp(rng.normal(0.0, 1.0, n - 1)) * 5.0
    cols = smooth(np.eye(n)[:, :, None], np.tile(w, (n, 1)), np.tile(lam, (n, 1)))[:, :, 0, 0]
    hat = cols.T * w[None, :]  # S[i, j]: fit at i from data at j (weighted)
    spans = np.array([(10, 11), (25, 40), (0, 3), (60, 95), (117, 120), (70, 72)])
    e = np.zeros((len(spans), n))
    for i, (a, b) in enumerate(spans):
        e[i, a:b] = 1.0
    dense = e @ (np.diag(w) @ (np.eye(n) - hat)) @ e.T
    resp = step_responses(spans.ravel(), w, lam, n, n)  # windows cover the whole take
    assert np.allclose(segment_gram(spans, resp), 0.5 * (dense + dense.T), atol=1e-9)


def test_clean_many_is_bit_identical_for_channels_needing_different_rounds():
    """A clean channel next to heavily corrupted ones: each comes out exactly as alone (they
    differed by up to 3.6 mm when every channel ran until the slowest was done)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    from synth import corrupt

    from mocap_clean.core import clean_many

    truth, _ = walk(120, 30)
    chans = [
        corrupt(truth + 0.1 * k, 120, np.random.default_rng(10 + k), 0.003 + 0.001 * k, sw, po, 0)[
            0
        ]
        for k, (sw, po) in enumerate([(0, 0), (40, 40), (5, 60), (60, 5), (0, 80)])
    ]
    batch = clean_many(np.stack(chans), 120)
    for k, y in enumerate(chans):
        alone = clean_positions(y, 120)
        assert np.array_equal(batch.position[k], alone.position), k
        assert np.array_equal(batch.acceleration[k], alone.acceleration), k
        assert batch.report[k] == alone.report, k
