"""Public entry points: :func:`clean_positions` for one trajectory, :func:`clean_many` for C."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .chunks import robust_clean_chunked
from .duplicates import quintic_fill, repeat_pattern
from .paper2016 import wavelet_kalman
from .params import MIN_FRAMES, Params
from .robust import MEASURABLE_NOISE_M
from .rows import rowsum

#: A take whose largest correction exceeds this, mm, gets a warning: check it.
WARN_CORRECTION_MM = 50.0


@dataclass(frozen=True)
class CleanReport:
    """What a clean did to one trajectory.

    Attributes
    ----------
    method : str
        ``"robust"`` or ``"wavelet_kalman"``.
    frames : int
        N.
    fps : float
        Frame rate, Hz.
    noise_mm : tuple of 3 float
        Estimated white-noise standard deviation per axis, mm (for ``wavelet_kalman``, a
        robust estimate from third differences; the filter itself uses its fixed R).
    frames_repaired : int
        Frames the outlier stage replaced or treated as missing (gaps included).
    frames_missing : int
        Input rows that were NaN.
    largest_correction_mm : float
        Largest 3-D distance between an input frame and its cleaned position, mm.
    rms_jerk_before, rms_jerk_after : float
        RMS of the third difference / T^3 over the take, m/s^3 (before: over frames whose
        four samples are all valid).
    segments : tuple of (start, stop, offset_mm)
        Displaced segments found (robust method): frames start..stop-1, offset in mm.
    warnings : tuple of str
        What the user should check: a correction over :data:`WARN_CORRECTION_MM`, a fill
        longer than ``bridge_max_s``, frames the safety net kept raw.
    frames_kept_raw : int
        Frames the robust method kept at their raw value because the model wanted to move
        them further than its safety bound (see ``notes``).
    notes : tuple of str
        How the take was treated (no measurable noise, holds kept, duplicated frames).
    largest_correction_frame : int
        The frame (row index) of the largest correction; -1 without a valid frame.
    repairs : tuple of (start, stop, largest_mm)
        Each run of repaired frames (rows start..stop-1: pops, swaps, fills) and the largest
        correction in it, mm (0 for a run of missing frames only): what the panel's previous
        / next repair buttons step through.
    """

    method: str
    frames: int
    fps: float
    noise_mm: tuple[float, float, float]
    frames_repaired: int
    frames_missing: int
    largest_correction_mm: float
    rms_jerk_before: float
    rms_jerk_after: float
    segments: tuple[tuple[int, int, tuple[float, float, float]], ...] = ()
    warnings: tuple[str, ...] = ()
    frames_kept_raw: int = 0
    notes: tuple[str, ...] = ()
    largest_correction_frame: int = -1
    repairs: tuple[tuple[int, int, float], ...] = ()

    @property
    def jerk_reduction(self) -> float:
        """rms_jerk_before / rms_jerk_after (dimensionless; inf if the result has no jerk)."""
        if self.rms_jerk_after == 0:
            return math.inf if self.rms_jerk_before > 0 else 1.0
        return self.rms_jerk_before / self.rms_jerk_after

    def as_dict(self) -> dict:
        """JSON-ready dictionary (plain floats, lists)."""
        return {
            "method": self.method,
            "frames": self.frames,
            "fps": self.fps,
            "noise_mm": list(self.noise_mm),
            "frames_repaired": self.frames_repaired,
            "frames_missing": self.frames_missing,
            "largest_correction_mm": self.largest_correction_mm,
            "rms_jerk_before": self.rms_jerk_before,
            "rms_jerk_after": self.rms_jerk_after,
            "jerk_reduction": self.jerk_reduction,
            "segments": [[a, b, list(o)] for a, b, o in self.segments],
            "warnings": list(self.warnings),
            "frames_kept_raw": self.frames_kept_raw,
            "notes": list(self.notes),
            "largest_correction_frame": self.largest_correction_frame,
            "repairs": [list(r) for r in self.repairs],
        }


@dataclass(frozen=True)
class CleanResult:
    """Cleaned trajectory.

    Attributes
    ----------
    position : ndarray, shape (N, 3) or (C, N, 3)
        m.
    velocity : ndarray, same shape
        m/s.
    acceleration : ndarray, same shape
        m/s^2.
    repaired : ndarray of bool, shape (N,) or (C, N)
        Frames replaced or treated as missing by the outlier stage (and input gaps).
    report : CleanReport or list of CleanReport
        One report, or one per channel for :func:`clean_many`.
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    repaired: np.ndarray
    report: CleanReport | list[CleanReport] = field(repr=False)


def runs_of(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in a (N,) bool array, stop exclusive."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def repair_runs(repaired: np.ndarray, size: np.ndarray) -> tuple[tuple[int, int, float], ...]:
    """(start, stop, largest size) of each run of True in ``repaired`` (N,) bool, the size the
    largest finite value of ``size`` (N,) in the run (0 if none is finite)."""
    out = []
    for a, b in runs_of(repaired):
        s = size[a:b][np.isfinite(size[a:b])]
        out.append((a, b, float(s.max()) if len(s) else 0.0))
    return tuple(out)


def missing_frames_warning(count: int) -> str:
    """The report's warning about ``count`` missing frames (NaN rows) filled by the model."""
    return f"{count} missing frames (NaN rows) filled"


def _validate(positions: object, fps: object, batched: bool) -> tuple[np.ndarray, float]:
    arr = np.array(positions, dtype=np.float64, copy=True, order="C")  # never touch the input
    want = "(C, N, 3)" if batched else "(N, 3)"
    if arr.ndim != (3 if batched else 2) or arr.shape[-1] != 3:
        raise ValueError(f"positions must be an array of shape {want}, got shape {arr.shape}")
    fps = _validate_fps(fps)
    if not batched:
        arr = arr[None]
    if np.isinf(arr).any():
        raise ValueError("positions contain +-inf; mark missing frames with NaN rows instead")
    valid = ~np.isnan(arr).any(axis=-1)
    for c in range(arr.shape[0]):
        count = int(valid[c].sum())
        where = f" (channel {c})" if batched else ""
        if count == 0:
            raise ValueError(f"positions are all NaN{where}: nothing to clean")
        if count < MIN_FRAMES:
            raise ValueError(
                f"need at least {MIN_FRAMES} valid frames{where}, got {count} of {arr.shape[1]}"
            )
    return arr, fps


def _validate_fps(fps: object) -> float:
    if isinstance(fps, bool) or not isinstance(fps, int | float | np.floating | np.integer):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    fps = float(fps)
    if not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    return fps


def _rms_jerk(p: np.ndarray, valid: np.ndarray | None, fps: float) -> np.ndarray:
    """RMS of |third difference| * fps^3 per channel (over windows of four valid frames)."""
    z = p[:, 3:] - 3 * p[:, 2:-1] + 3 * p[:, 1:-2] - p[:, :-3]
    if valid is None or valid.all():
        return np.sqrt(np.mean(rowsum(z * z), axis=1)) * fps**3
    ok = valid[:, 3:] & valid[:, 2:-1] & valid[:, 1:-2] & valid[:, :-3]
    sq = rowsum(np.where(ok[..., None], z, 0.0) ** 2)
    return np.sqrt(sq.sum(axis=1) / np.maximum(ok.sum(axis=1), 1)) * fps**3


def _run(
    arr: np.ndarray, fps: float, params: Params, compound_events: bool = True
) -> tuple[dict, list[CleanReport]]:
    c_, n, _ = arr.shape
    valid = ~np.isnan(arr).any(axis=-1)
    # the smoother works relative to each channel's mean (conditioning, translation
    # invariance); the paper's filter runs on the input as given
    centre = np.zeros((c_, 3))
    if params.method == "robust":
        centre = np.array([arr[c, valid[c]].mean(axis=0) for c in range(c_)])
    y = arr - centre[:, None, :]
    warnings: list[list[str]] = [[] for _ in range(c_)]
    notes: list[list[str]] = [[] for _ in range(c_)]
    seg_lists: list[list] = [[] for _ in range(c_)]
    kept_raw = np.zeros(c_, int)
    if params.method == "robust":
        pos, vel, acc, rep, noise_m, kept_raw = _robust(
            y, valid, fps, params, warnings, notes, seg_lists, compound_events
        )
        _hold_missing_ends(pos, vel, acc, valid, int(params.bridge_max_s * fps))
    else:
        pos, vel, acc, rep, noise_m, lv = _paper(y, valid, fps, params)
        if lv < params.wavelet_levels:
            for w in warnings:
                w.append(f"take too short for {params.wavelet_levels} wavelet levels; used {lv}")
    rep = rep | ~valid
    pos = pos + centre[:, None, :]
    for c in range(c_):
        if not valid[c].all():
            warnings[c].append(missing_frames_warning(int((~valid[c]).sum())))
            longest = _longest_run(~valid[c])
            if longest > params.bridge_max_s * fps:
                warnings[c].append(
                    f"a gap of {longest} frames ({longest / fps:.2f} s) is longer than "
                    f"bridge_max_s ({params.bridge_max_s:g} s): its fill is a guess"
                )
    dist = np.sqrt(rowsum((pos - arr) ** 2))
    largest = np.where(valid, dist, 0.0).max(axis=1)
    for c in range(c_):
        if largest[c] * 1e3 > WARN_CORRECTION_MM:
            frame = int(np.argmax(np.where(valid[c], dist[c], -1.0)))
            warnings[c].append(
                f"largest correction {largest[c] * 1e3:.1f} mm at frame {frame} "
                f"(over {WARN_CORRECTION_MM:g} mm): check the take there"
            )
    at = [int(np.argmax(np.where(valid[c], dist[c], -1.0))) if valid[c].any() else -1
          for c in range(c_)]  # fmt: skip
    jb = _rms_jerk(arr, valid, fps)
    ja = _rms_jerk(pos, None, fps)
    reports = [
        CleanReport(
            method=params.method,
            frames=n,
            fps=fps,
            noise_mm=tuple(float(v) * 1e3 for v in noise_m[c]),
            frames_repaired=int(rep[c].sum()),
            frames_missing=int((~valid[c]).sum()),
            largest_correction_mm=float(largest[c]) * 1e3,
            rms_jerk_before=float(jb[c]),
            rms_jerk_after=float(ja[c]),
            segments=tuple(seg_lists[c]),
            warnings=tuple(warnings[c]),
            frames_kept_raw=int(kept_raw[c]),
            notes=tuple(notes[c]),
            largest_correction_frame=at[c],
            repairs=repair_runs(rep[c], np.where(valid[c], dist[c], np.nan) * 1e3),
        )
        for c in range(c_)
    ]
    return {"position": pos, "velocity": vel, "acceleration": acc, "repaired": rep}, reports


def _robust(y, valid, fps, params, warnings, notes, seg_lists, compound_events=True):
    """The robust cleaner on every channel: the channels in one vectorised call, except those
    whose frames repeat in a regular pattern, each cleaned at its true rate and filled in
    (a long take in overlapping windows, a bounded number of channels at once:
    :mod:`.chunks`)."""
    c_, n, _ = y.shape
    pos, vel, acc = np.empty_like(y), np.empty_like(y), np.empty_like(y)
    rep = np.zeros((c_, n), bool)
    noise_m = np.empty((c_, 3))
    kept_raw = np.zeros(c_, int)
    patterns = [repeat_pattern(y[c], valid[c]) for c in range(c_)]
    plain = [c for c in range(c_) if patterns[c] is None]
    groups = [(plain, None)] if plain else []
    groups += [([c], patterns[c]) for c in range(c_) if patterns[c] is not None]
    for chans, pattern in groups:
        if pattern is None:
            fit = robust_clean_chunked(
                y[chans], valid[chans], fps, params, compound_events=compound_events
            )
            f = fps
        else:
            f = fps / pattern.k
            sub = y[chans][:, pattern.source]
            fit = robust_clean_chunked(
                sub, np.ones(sub.shape[:2], bool), f, params, compound_events=compound_events
            )
        for i, c in enumerate(chans):
            segs = [(s.start, s.stop, tuple(1e3 * v for v in s.offset)) for s in fit.segments[i]]
            _robust_notes(fit, i, f, params, warnings[c], notes[c])
            noise_m[c] = fit.noise_axis_m[i]
            if pattern is None:
                pos[c], vel[c], acc[c] = fit.position[i], fit.velocity[i], fit.acceleration[i]
                rep[c] = fit.repaired[i]
                kept_raw[c] = int(fit.kept_raw[i].sum())
                seg_lists[c] = segs
                continue
            pos[c], vel[c], acc[c] = quintic_fill(
                pattern, n, fps, fit.position[i], fit.velocity[i], fit.acceleration[i]
            )
            # frames follow their sample: a repaired sample's frames are repaired
            sample = np.clip(np.searchsorted(pattern.grid, np.arange(n), side="right") - 1, 0, None)
            rep[c] = fit.repaired[i][sample]
            kept_raw[c] = int(fit.kept_raw[i][sample].sum())
            frame_of = np.append(np.maximum(pattern.grid, 0), n)
            seg_lists[c] = [(int(frame_of[a]), int(frame_of[b]), o) for a, b, o in segs]
            notes[c].insert(
                0,
                f"every sample is held for {pattern.k} frames (a {f:.4g} fps take re-timed to "
                f"{fps:.4g} fps): cleaned at {f:.4g} fps, the frames in between filled smoothly",
            )
    return pos, vel, acc, rep, noise_m, kept_raw


def _longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of True in a 1-D bool array."""
    if not mask.any():
        return 0
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return int((np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)).max())


def _robust_notes(fit, c: int, fps: float, params: Params, warnings: list, notes: list) -> None:
    """What the robust cleaner decided about channel c, in words."""
    if not fit.measurable[c]:
        notes.append(
            f"no measurable noise (below {MEASURABLE_NOISE_M * 1e3:g} mm: keyed, synthetic or "
            "already cleaned): kept as it is, except repaired frames"
        )
    held = fit.holds_missing[c]
    if held.any():
        longest = _longest_run(held)
        notes.append(f"{int(held.sum())} held frames treated as dropout fills")
        if longest > params.bridge_max_s * fps:
            warnings.append(
                f"a hold of {longest} frames ({longest / fps:.2f} s) was treated as a dropout "
                f"and filled, longer than bridge_max_s ({params.bridge_max_s:g} s)"
            )
    kept = int(fit.kept_raw[c].sum())
    if kept:
        warnings.append(
            f"{kept} frames kept raw: the smoother would have moved them more than "
            f"{fit.safety_bound_m[c] * 1e3:.0f} mm (the safety bound, max(8 x noise, 30 mm))"
        )


def _hold_missing_ends(pos, vel, acc, valid, reach: int) -> None:
    """Missing frames at a take's start or end are extrapolated by the model for at most
    ``reach`` frames (bridge_max_s); beyond that the position is held, at rest."""
    for c in range(valid.shape[0]):
        idx = np.flatnonzero(valid[c])
        first, last = idx[0], idx[-1]
        lo, hi = max(first - reach, 0), min(last + reach, valid.shape[1] - 1)
        for sl, edge in ((slice(0, lo), lo), (slice(hi + 1, None), hi)):
            pos[c, sl] = pos[c, edge]
            vel[c, sl] = 0.0
            acc[c, sl] = 0.0


def _paper(y: np.ndarray, valid: np.ndarray, fps: float, params: Params):
    """The 2016 pipeline per axis; gaps are filled linearly before it (the paper has none)."""
    c_, n, _ = y.shape
    filled = y.copy()
    frames = np.arange(n)
    for c in range(c_):
        if not valid[c].all():
            for ax in range(3):
                filled[c, ~valid[c], ax] = np.interp(
                    frames[~valid[c]], frames[valid[c]], y[c, valid[c], ax]
                )
    flat = np.ascontiguousarray(filled.transpose(0, 2, 1).reshape(c_ * 3, n))
    out = wavelet_kalman(flat, fps, params)

    def back(a: np.ndarray) -> np.ndarray:
        return a.reshape(c_, 3, n).transpose(0, 2, 1)

    rep = back(out["clamped"]).any(axis=-1)
    # robust per-axis noise for the report: MAD of third differences (20 R for white noise),
    # from at most ~8,000 of them per channel
    base = np.arange(0, n - 3, max(1, n // 8000))
    z = filled[:, base + 3] - 3 * filled[:, base + 2] + 3 * filled[:, base + 1] - filled[:, base]
    noise_m = np.median(np.abs(z - np.median(z, axis=1, keepdims=True)), axis=1)
    noise_m = noise_m / 0.6745 / math.sqrt(20.0)
    return (
        back(out["position"]),
        back(out["velocity"]),
        back(out["acceleration"]),
        rep,
        noise_m,
        out["wavelet_levels"] if params.use_wavelet_acceleration else params.wavelet_levels,
    )


def clean_positions(positions: np.ndarray, fps: float, params: Params | None = None) -> CleanResult:
    """Clean one 3-D trajectory (e.g. a hip bone's world-space location).

    Parameters
    ----------
    positions : array_like, shape (N, 3)
        World-space positions, m, one row per frame at the constant rate ``fps``. A row
        containing NaN is a missing frame: it is filled by the model, never propagated.
        At least :data:`MIN_FRAMES` rows must be valid. The input is never modified.
    fps : float
        Frame rate, Hz (finite, > 0).
    params : Params, optional
        ``None`` is ``Params()``, the recommended default; ``Params.paper2016()`` is the
        published method.

    Returns
    -------
    CleanResult
        position (N, 3) m, velocity (N, 3) m/s, acceleration (N, 3) m/s^2,
        repaired (N,) bool, report.

    Raises
    ------
    ValueError
        Wrong shape, too few valid frames, all rows NaN, inf values, or bad ``fps``.
    """
    params = Params() if params is None else params
    arr, fps = _validate(positions, fps, batched=False)
    out, reports = _run(arr, fps, params)
    return CleanResult(**{k: v[0] for k, v in out.items()}, report=reports[0])


def clean_many(
    positions: np.ndarray,
    fps: float,
    params: Params | None = None,
    *,
    compound_events: bool = True,
) -> CleanResult:
    """Clean C trajectories of equal length at once (bones of one take, or takes).

    Equal to C separate :func:`clean_positions` calls; the numerical work is vectorised over C.

    Parameters
    ----------
    positions : array_like, shape (C, N, 3)
        m; NaN rows are missing frames.
    fps : float
        Hz.
    params : Params, optional
    compound_events : bool
        Search for compound glitches (swaps and pops nested, chained or overlapping: see
        :func:`mocap_clean.core.outliers.score_segments`); the rotations' passes
        (:mod:`.rotations`) leave it off, their glitches are a joint's own.

    Returns
    -------
    CleanResult
        Arrays with the leading C axis; ``report`` is a list of C reports.
    """
    params = Params() if params is None else params
    arr, fps = _validate(positions, fps, batched=True)
    out, reports = _run(arr, fps, params, compound_events)
    return CleanResult(**out, report=reports)
