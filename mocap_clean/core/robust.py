"""The default cleaner: robust, zero-lag, self-tuning smoothing of a 3-D trajectory.

1. Frames that exactly repeat the previous one (dropout fills) are treated as missing.
2. The noise R and smoothing level are estimated from the take (:mod:`.noise`), first
   robustly (pops shrunk), later on the repaired take, and refined in ~1 s windows.
3. Displaced segments (marker swaps, pops) are found against the current smooth fit and
   tested for a constant offset (:mod:`.outliers`); short ones are left out and bridged by the
   motion model, long ones keep their frames with their fitted offset removed.
4. Steps 2-3 repeat until nothing new is found; the zero-lag smoother (:mod:`.smoother`) then
   gives position, velocity and acceleration as its states.

Every threshold is physical (m, s) or in units of the take's own noise, so one set of defaults
holds at any fps, noise level and speed. All decisions use 3-D norms and the axes share one
smoothing, so the result does not depend on the performer's heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import noise
from .outliers import (
    Segment,
    StepResponses,
    candidate_segments,
    chi2_3dof_quantile,
    drop_holes,
    dropout_holds,
    motion_explained,
    profile_neighbours,
    repeated_frames,
    residual_steps,
    score_segments,
    segment_gram,
    select_segments,
    step_responses,
)
from .params import Params
from .rows import norm
from .smoother import ORDER, LastSolve, smooth

_MAX_ROUNDS = 12

#: Noise below this (per axis, m, from the top of the spectrum: noise.high_band_noise) is at
#: the level of number formatting: BVH files carry 6 decimals (1e-6 m in a metre take),
#: Blender stores keys as float32 (1.4e-6 m of rounding noise at 50 m from the origin). A take
#: that quiet (keyed, synthetic) is returned unchanged except for repairs. Real captures
#: measure 0.02-1 mm here (CMU 94_01: 0.019 mm).
MEASURABLE_NOISE_M = 2e-6

#: The safety net: outside repaired frames, the result stays within max(this x the noise,
#: SAFETY_MIN_M) of the raw take; frames the model wants to move further are kept raw.
SAFETY_SIGMAS = 8.0
SAFETY_MIN_M = 0.030
_PIN_WEIGHT = 1e4  # weight that holds a kept-raw frame to its measurement
#: A bad first or last frame (or frames, up to this long, s) is repaired before anything
#: next to it: a reference pose on frame 0, a take cut in a glitch.
_END_FRAMES_S = 0.02


@dataclass
class RobustFit:
    """Per-channel output of :func:`robust_clean` (arrays carry the leading channel axis)."""

    position: np.ndarray  # (C, N, 3) m
    velocity: np.ndarray  # (C, N, 3) m/s
    acceleration: np.ndarray  # (C, N, 3) m/s^2
    repaired: np.ndarray  # (C, N) bool
    noise_axis_m: np.ndarray  # (C, 3) m
    segments: list[list[Segment]] = field(default_factory=list)
    measurable: np.ndarray | None = None  # (C,) bool: noise above number formatting
    holds_missing: np.ndarray | None = None  # (C, N) bool: holds treated as dropout fills
    kept_raw: np.ndarray | None = None  # (C, N) bool: frames the safety net kept raw
    safety_bound_m: np.ndarray | None = None  # (C,) m


def _fill_linear(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Replace frames of zero weight by linear interpolation (ends: nearest frame)."""
    out = y.copy()
    frames = np.arange(y.shape[1])
    for c in range(y.shape[0]):
        good = w[c] > 0
        if good.all():
            continue
        for ax in range(3):
            out[c, ~good, ax] = np.interp(frames[~good], frames[good], y[c, good, ax])
    return out


def _apply_segments(
    y: np.ndarray, base_w: np.ndarray, segments: list[list[Segment]], bridge_len: float
) -> tuple[np.ndarray, np.ndarray]:
    """Observations with offsets removed and weights with bridged segments left out."""
    yw = y.copy()
    w = base_w.copy()
    for c, segs in enumerate(segments):
        for s in segs:
            if s.length <= bridge_len:
                w[c, s.start : s.stop] = 0.0
            else:
                yw[c, s.start : s.stop] -= np.asarray(s.offset)
    return yw, w


def _smoothing(
    y: np.ndarray,
    w: np.ndarray,
    fit: np.ndarray | None,
    params: Params,
    fps: float,
    local: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lam per interval (C, N-1), R (C,), R per axis (C, 3)) from the repaired take.

    ``fit`` fills the frames of zero weight (linear interpolation when None). Pops that are
    not repaired yet are shrunk first; ``local`` adds the windowed re-estimation, which is only
    safe once the displaced segments are repaired (it would follow them otherwise).
    """
    filled = _fill_linear(y, w) if fit is None else np.where(w[..., None] > 0, y, fit)
    z = noise.differences(filled)
    if fit is None:
        # before any repair, pops would pass for noise: shrink them. Afterwards what is left
        # (small steps and glitches below the repair threshold) counts as noise, so the
        # smoother does not follow it into spikes of acceleration.
        z = noise.clip_norm(z)
    lam_g, r, r_axis = noise.estimate_global(z, params.noise_m)
    n = y.shape[1]
    window = int(round(params.adapt_window_s * fps))
    if local and params.adapt_window_s > 0 and window >= 16:
        lam = noise.estimate_local(z, r, lam_g, max(window, 32), n - 1)
    else:
        lam = np.repeat(lam_g[:, None], n - 1, axis=1)
    return lam, r, r_axis


def _retest(segments, chi2_kept, resid, r, chi2_min, need) -> list[Segment]:
    """The accepted segments that are still significant and large enough.

    Kept segments (``chi2_kept``: index -> chi-square from the joint offset covariance) are
    judged on their jointly fitted offsets; bridged ones on their deleted residual (their
    frames are left out of the fit), whose variance is at most R (1 + 1/L) per axis.
    """
    out = []
    for i, s in enumerate(segments):
        if i in chi2_kept:
            off = np.asarray(s.offset)
            chi2 = chi2_kept[i]
        else:
            off = resid[s.start : s.stop].mean(axis=0)
            chi2 = float(off @ off) / (r * (1.0 + 1.0 / s.length))
        small = math.sqrt(float(off @ off)) < (need[0] if s.length == 1 else need[1])
        if chi2 >= chi2_min and not small:
            out.append(s)
    return out


def _updated_residual(
    resid: np.ndarray, spans: np.ndarray, step: np.ndarray, resp: StepResponses
) -> np.ndarray:
    """The residual (N, 3) m once the offsets of the kept ``spans`` (K, 2) grow by ``step``
    (K, 3) m: removing e_j d_j more from the observations moves the residual by
    -(I - S) e_j d_j, the segment's response (``resp`` holds its edges)."""
    out = resid.copy()
    length = resp.h.shape[1]
    for (a, b), d in zip(spans, step, strict=True):
        ra, rb = resp.rows(np.array([a, b]))
        lo = int(min(resp.start[ra], resp.start[rb]))
        frames = np.arange(lo, min(len(resid), int(max(resp.start[ra], resp.start[rb])) + length))
        h = resp.at(np.full(len(frames), ra), frames) - resp.at(np.full(len(frames), rb), frames)
        out[frames] -= h[:, None] * d[None, :]
    return out


def _pad_frames(lam: np.ndarray) -> int:
    """Context for local solves: several smoothing lengths (lam^(1/2p) frames) either side."""
    length = float(np.max(lam)) ** (1.0 / (2 * ORDER))
    return int(min(400, math.ceil(3.0 * length) + 6))


def robust_clean(
    y: np.ndarray, valid: np.ndarray, fps: float, params: Params, compound_events: bool = True
) -> RobustFit:
    """Clean C trajectories.

    Parameters
    ----------
    y : ndarray, shape (C, N, 3)
        Positions, m (any value where not ``valid``).
    valid : ndarray of bool, shape (C, N)
        Frames with a measurement.
    fps : float
        Frame rate, Hz.
    params : Params
        ``method="robust"`` parameters.
    compound_events : bool
        Also test candidates with a large step inside them as compound events, split into
        parts (:func:`.outliers.score_segments`).
    """
    c_, n, _ = y.shape
    dt = 1.0 / fps
    y = np.where(valid[..., None], y, 0.0)
    # the noise first, with exact repeats left out (a repeated value carries no new noise);
    # it decides whether repeats can be dropout fills at all
    est = ~repeated_frames(y, valid)
    first = _smoothing(y, (valid & est).astype(float), None, params, fps, local=False)
    r_axis0 = first[2]
    sigma0 = np.sqrt(r_axis0.max(axis=1))
    z = noise.clip_norm(noise.differences(_fill_linear(y, (valid & est).astype(float))))
    # over the whole take, or (a looped take: its exact repeats empty the top band of the
    # whole take's spectrum) in windows shorter than a loop
    measurable = noise.high_band_noise(z) > MEASURABLE_NOISE_M
    if not measurable.all() and z.shape[1] > noise.HIGH_BAND_WINDOW:
        measurable |= noise.windowed_high_band_noise(z) > MEASURABLE_NOISE_M
    if params.holds_are_dropouts:
        held = dropout_holds(y, valid, sigma0, measurable)
    else:
        held = np.zeros_like(valid)
    base_w = (valid & ~held).astype(float)
    max_len = max(1, int(round(params.outlier_max_segment_s * fps)))
    bridge_len = params.bridge_max_s * fps
    chi2_min = chi2_3dof_quantile(params.outlier_false_alarm)
    end_first = max(1, int(round(_END_FRAMES_S * fps)))
    segments: list[list[Segment]] = [[] for _ in range(c_)]
    dropped: list[set[tuple[int, int]]] = [set() for _ in range(c_)]
    need = (params.pop_min_offset_m, params.swap_min_offset_m)

    if held.any():
        lam, r, r_axis = _smoothing(y, base_w * est, None, params, fps, local=False)
    else:  # the same weights as the first estimate: the same answer
        lam, r, r_axis = (a.copy() for a in first)
    yw, w = y, base_w
    # per channel: detect with one global smoothing first, then with the adapted one; a
    # channel that is done keeps its state while others go on (so each channel comes out as
    # it would alone)
    local = np.zeros(c_, bool)
    done = np.zeros(c_, bool)
    scale = np.maximum(np.abs(y).max(axis=(1, 2)), 1.0)
    searching = max_len >= 1 and params.outlier_max_segment_s != 0
    # the final solve often repeats the last round's precise one exactly: solved once
    memo = LastSolve()
    for _ in range(_MAX_ROUNDS):
        if not searching and local.all():
            break  # adapted and nothing to search for: the fit of another round is unused
        yw, w = _apply_segments(y, base_w, segments, bridge_len)
        # detection only needs the fit to well below the noise: skip the precise second step
        # where the one-step rounding (~ lam x 1e3 x eps x |y|) is far below it (per channel,
        # so a channel cleans the same alone or with others)
        rough = lam.max(axis=1) * 1e3 * 2.2e-16 * scale < 1e-3 * np.sqrt(r)
        if not searching and (w * est > 0).all():
            # nothing to search and no frame to fill: the fit would be used only where the
            # re-estimation fills left-out frames, and there are none (it takes the
            # observations everywhere) - the same bits without the solve
            fit = yw
        else:
            fit = smooth(yw, w, lam, precise=~rough, memo=memo)[:, :, 0, :]
        found = np.zeros(c_, bool)
        for c in range(c_):
            if not searching:
                break
            if done[c]:
                continue
            resid = yw[c] - fit[c]
            usable = w[c] > 0
            pad = _pad_frames(lam[c])
            steps = residual_steps(resid, usable)
            wres = w[c][:, None] * resid
            kept_spans = np.array(
                [(s.start, s.stop) for s in segments[c] if s.length > bridge_len],
                dtype=np.int64,
            ).reshape(-1, 2)
            cands = np.array(
                candidate_segments(
                    steps,
                    float(r[c]),
                    0.5 * params.pop_min_offset_m,
                    max_len,
                    wres,
                    # a swap chained to a repaired one (its tail past a shorter one nested
                    # at its start) starts where that one stops: its jump there is shared
                    # with the repair's offset, which took part of it, and can look small
                    extra_edges=kept_spans.ravel() if compound_events else None,
                ),
                dtype=np.int64,
            ).reshape(-1, 2)
            edges = cands.ravel()
            if compound_events:
                edges = np.concatenate([edges, kept_spans.ravel()])
            resp = step_responses(edges, w[c], lam[c], pad + 2, pad)
            hits = np.unique(cands[(cands > 0) & (cands < n)])
            data = (yw[c], usable, float(np.sqrt(r[c])))
            compounds: list | None = [] if compound_events else None
            tested = score_segments(
                cands, wres, resp, float(r[c]), steps, hits, data, compounds, chi2_min, need
            )
            if compound_events:
                # a candidate next to a kept repair is judged with that repair refit with it
                tested = profile_neighbours(tested, kept_spans, resp, wres, float(r[c]), pad)
                tested = drop_holes(tested, resp, wres, float(r[c]), chi2_min)
            # a smoothing heavy enough for the motion around rounds off a jump's flight
            tested = motion_explained(tested, yw[c], usable, float(r[c]), chi2_min, fps, need[1])
            tested = [t for t in tested if (t[0], t[1]) not in dropped[c]]
            compounds = [
                t for t in compounds or [] if not any((p[0], p[1]) in dropped[c] for p in t[2])
            ]
            new = select_segments(tested, segments[c], chi2_min, need, pad, n, end_first, compounds)
            # joint GLS update of the offsets this fit was made with: one Newton step is exact
            # (in the adapted phase; the global phase only places the segments)
            kept = [i for i, s in enumerate(segments[c]) if s.length > bridge_len]
            adapted = local[c] or params.adapt_window_s == 0
            chi2_now = {}
            resid_now = resid
            if kept and adapted:
                spans = np.array([(segments[c][i].start, segments[c][i].stop) for i in kept])
                # (the round's responses hold the kept edges when compounds are searched:
                # each edge's window solves to the same bits in any batch)
                resp_kept = (
                    resp
                    if compound_events
                    else step_responses(spans.ravel(), w[c], lam[c], pad + 2, pad)
                )
                gram = segment_gram(spans, resp_kept)
                wr = np.concatenate([np.zeros((1, 3)), np.cumsum(w[c][:, None] * resid, 0)])
                rhs = np.array([wr[b] - wr[a] for a, b in spans])
                step = np.linalg.lstsq(gram, rhs, rcond=1e-10)[0]
                if compound_events:
                    # the bridged segments are re-tested on the residual of the updated
                    # offsets (a pop next to a swap: on the stale fit, it carries the part of
                    # itself that the swap's offset had absorbed)
                    resid_now = _updated_residual(resid, spans, step, resp_kept)
                # the offsets' joint covariance is R G^-1
                var = np.diag(np.linalg.pinv(gram, rcond=1e-10)) * float(r[c])
                for i, d, v in zip(kept, step, var, strict=True):
                    old = segments[c][i]
                    off = np.asarray(old.offset) + d
                    segments[c][i] = Segment(old.start, old.stop, tuple(map(float, off)), old.chi2)
                    chi2_now[i] = float(off @ off) / max(v, 1e-300)
            if adapted and segments[c]:
                # re-test every accepted segment now that its neighbours are repaired too: a
                # segment accepted next to an unrepaired swap may have been that swap's drag
                keep = _retest(segments[c], chi2_now, resid_now, float(r[c]), chi2_min, need)
                if len(keep) < len(segments[c]):
                    dropped[c] |= {(s.start, s.stop) for s in segments[c] if s not in keep}
                    segments[c] = keep
                    found[c] = True
            if new:
                segments[c] = segments[c] + new
                found[c] = True
        quiet = ~found & ~done
        finished = quiet & (local | (params.adapt_window_s == 0))
        done |= finished
        local |= quiet & ~finished  # nothing new in the global phase: adapt, go on
        if done.all():
            break
        yw, w = _apply_segments(y, base_w, segments, bridge_len)
        for phase in (False, True):  # re-estimate the channels still going, by their phase
            idx = np.flatnonzero(~done & (local == phase))
            if len(idx):
                lam[idx], r[idx], r_axis[idx] = _smoothing(
                    yw[idx], (w * est)[idx], fit[idx], params, fps, local=phase
                )
    # the result: with the last Newton step the offsets are the joint least-squares optimum
    # for the final smoothing; solved precisely
    yw, w = _apply_segments(y, base_w, segments, bridge_len)
    repaired = w == 0
    for c, segs in enumerate(segments):
        for s in segs:
            repaired[c, s.start : s.stop] = True
    sigma = np.sqrt(np.maximum(r_axis.max(axis=1), r_axis0.max(axis=1)))
    # the user's strength scales the final smoothing only (the search above and its repairs
    # are the same at any strength): as if the noise's standard deviation were `smoothing`
    # times the estimate, i.e. lam = R / (q T^5) times its square; the safety net widens
    # with it (a stronger smoothing is asked to move frames further)
    strength = float(params.smoothing)
    if strength != 1.0:
        lam = np.clip(lam * strength**2, noise.LAM_MIN, noise.LAM_MAX)
    bound = np.maximum(SAFETY_SIGMAS * max(strength, 1.0) * sigma, SAFETY_MIN_M)
    states, kept_raw = _solve_within_bound(y, yw, w, lam, repaired, bound, memo=memo)
    position = states[:, :, 0, :].copy()
    # no measurable noise: nothing to smooth; the take comes back as it was, repairs aside
    for c in np.flatnonzero(~measurable):
        keep = valid[c] & ~repaired[c]
        position[c, keep] = y[c, keep]
    return RobustFit(
        position=position,
        velocity=states[:, :, 1, :] / dt,
        acceleration=states[:, :, 2, :] / dt**2,
        repaired=repaired,
        noise_axis_m=np.sqrt(r_axis),
        segments=segments,
        measurable=measurable,
        holds_missing=held,
        kept_raw=kept_raw,
        safety_bound_m=bound,
    )


def _solve_within_bound(y, yw, w, lam, repaired, bound, rounds: int = 4, memo=None):
    """The final precise solve, with the safety net: frames that are not repairs and that the
    fit would move more than ``bound`` (C,) m from the raw take are held to it (a heavy
    weight) and the take solved again; returns (states, kept_raw (C, N) bool). ``memo``:
    the clean's :class:`.smoother.LastSolve` (its last round's solve)."""
    kept = np.zeros(w.shape, bool)
    states = smooth(yw, w, lam, memo=memo)
    for _ in range(rounds):
        dev = norm(states[:, :, 0, :] - y)  # np.linalg.norm's bits (.rows)
        over = (dev > bound[:, None]) & ~repaired & ~kept
        if not over.any():
            break
        kept |= over
        states = smooth(yw, np.where(kept, _PIN_WEIGHT, w), lam, memo=memo)
    return states, kept
