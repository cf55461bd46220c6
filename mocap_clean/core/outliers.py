"""Finding dropouts, pops and marker swaps in a take.

A marker swap displaces the hip by a roughly constant 3-D offset for a few frames: against a
smooth fit, the residual jumps out at the segment's first frame and back after its last.
Candidate segments are therefore bounded by one-frame residual steps well above the noise, and
each is tested for a constant offset by generalised least squares: with S the smoother's hat
matrix and e the segment's indicator, the offset's estimate and information are

    delta = e^T W (I - S) y / g,    g = e^T W (I - S) e,    cov(delta) = R / g,

accepted when |delta|^2 g / R exceeds the chi-square (3 dof) quantile of the chosen false-alarm
rate and |delta| exceeds the physical minimum.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from . import memo as _memo
from .smoother import smooth

_BATCH = 256  # windows per batched solve (memory)


@functools.lru_cache(maxsize=64)  # (200 bisection steps: 3 ms, twice per channel clean)
def chi2_3dof_quantile(p: float) -> float:
    """x with P(chi^2_3 > x) = p, by bisection on the closed-form survival function."""

    def survival(x: float) -> float:
        return math.erfc(math.sqrt(x / 2)) + math.sqrt(2 * x / math.pi) * math.exp(-x / 2)

    lo, hi = 0.0, 400.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if survival(mid) > p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def repeated_frames(y: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Frames that repeat the previous frame exactly on all three axes, (C, N) bool."""
    same = np.zeros(valid.shape, bool)
    same[:, 1:] = valid[:, 1:] & valid[:, :-1] & np.all(y[:, 1:] == y[:, :-1], axis=-1)
    return same


def dropout_holds(
    y: np.ndarray, valid: np.ndarray, sigma: np.ndarray, measurable: np.ndarray
) -> np.ndarray:
    """Repeated frames that are dropout fills, to be treated as missing, (C, N) bool.

    A run of exactly repeated frames is a fill (the capture held the last value while the
    marker was lost) only where the evidence says so: the take has measurable noise (in a
    noise-free take, keyed, synthetic or already cleaned, repeats are real poses), the run is
    inside the take (a hold at the start or the end is the performer waiting, or a take
    trimmed there), and its end jumps back onto the motion: the next frame is further from
    the held value than noise alone explains (3-D, false-alarm rate 1e-4).

    Parameters
    ----------
    y : ndarray, shape (C, N, 3)
        Positions, m.
    valid : ndarray of bool, shape (C, N)
    sigma : ndarray, shape (C,)
        Noise standard deviation per axis, m.
    measurable : ndarray of bool, shape (C,)
        Channels whose noise is above the level of number formatting.
    """
    rep = repeated_frames(y, valid)
    out = np.zeros_like(rep)
    limit = np.sqrt(2.0 * chi2_3dof_quantile(1e-4)) * sigma  # |difference of two samples|
    for c in range(y.shape[0]):
        if not measurable[c] or not rep[c].any():
            continue
        idx = np.flatnonzero(valid[c])
        first, last = idx[0], idx[-1]
        r = np.concatenate([[False], rep[c], [False]])
        starts = np.flatnonzero(r[1:-1] & ~r[:-2])  # first repeated frame of each run
        stops = np.flatnonzero(r[1:-1] & ~r[2:]) + 1  # frame after the run
        for a, b in zip(starts, stops, strict=True):
            source = a - 1
            if source <= first or b > last or not valid[c, b]:
                continue  # a hold at the take's start or end is kept
            if np.linalg.norm(y[c, b] - y[c, source]) > limit[c]:
                out[c, a:b] = True
    return out


@dataclass(frozen=True)
class Segment:
    """Frames ``start`` .. ``stop - 1`` displaced by ``offset`` (m, shape (3,))."""

    start: int
    stop: int
    offset: tuple[float, float, float]
    chi2: float

    @property
    def length(self) -> int:
        return self.stop - self.start


def residual_steps(resid: np.ndarray, usable: np.ndarray) -> np.ndarray:
    """Step of the residual into each usable frame from the previous usable one, (N, 3) m."""
    steps = np.zeros_like(resid)
    idx = np.flatnonzero(usable)
    if len(idx) > 1:
        steps[idx[1:]] = np.diff(resid[idx], axis=0)
    return steps


def candidate_segments(
    steps: np.ndarray,
    r: float,
    step_min: float,
    max_len: int,
    weighted_resid: np.ndarray | None = None,
    cap: int = 1500,
    extra_edges: np.ndarray | None = None,
) -> list[tuple[int, int]]:
    """Segments bounded by residual steps: a jump out at ``start`` and back at ``stop``.

    Parameters
    ----------
    steps : ndarray, shape (N, 3)
        :func:`residual_steps` of observation minus smooth fit, m.
    r : float
        Noise variance per axis, m^2.
    step_min : float
        Smallest residual step that can bound a segment, m.
    max_len : int
        Longest segment, frames.
    weighted_resid : ndarray, shape (N, 3), optional
        w * residual; when given, pairs whose edges do not jump along the residual's mean
        direction over the segment are dropped.
    cap : int
        Most edges considered (the largest steps).
    extra_edges : ndarray of int, optional
        Frames that bound segments whatever their step there (the edges of repairs).
    """
    n = len(steps)
    size = np.sqrt(np.sum(steps**2, axis=1))
    # a step between two frames with independent noise has variance 2R per axis
    thr = max(math.sqrt(2.0 * r * chi2_3dof_quantile(1e-2)), step_min)
    hit = np.flatnonzero(size > thr)
    if len(hit) > cap:
        hit = np.sort(hit[np.argsort(size[hit])[-cap:]])
    edges = set(hit.tolist()) | {0, n}
    if extra_edges is not None:
        edges |= {int(e) for e in extra_edges if 0 < e < n}
    edges = sorted(edges)
    pairs = []
    # a segment that runs into a take end has one edge only: allow it a quarter of the length
    end_len = max(1, max_len // 4)
    for i, a in enumerate(edges[:-1]):
        for b in edges[i + 1 :]:
            if b - a > max_len:
                break
            if (a == 0 or b == n) and b - a > end_len:
                continue
            if not (a == 0 and b == n):
                pairs.append((a, b))
    if not pairs or weighted_resid is None:
        return pairs
    # cheap screen before the costly test: the residual's mean direction over the segment
    # must be where both edges jump (out at the start, back at the stop)
    p = np.array(pairs)
    cw = np.concatenate([np.zeros((1, 3)), np.cumsum(weighted_resid, axis=0)])
    mean = cw[p[:, 1]] - cw[p[:, 0]]
    unit = mean / np.maximum(np.linalg.norm(mean, axis=1, keepdims=True), 1e-300)
    ext = np.concatenate([steps, np.zeros((1, 3))])
    out_ok = (p[:, 0] == 0) | (np.sum(ext[p[:, 0]] * unit, axis=1) > 0)
    back_ok = (p[:, 1] == n) | (np.sum(ext[p[:, 1]] * unit, axis=1) < 0)
    keep = out_ok & back_ok
    return [pairs[i] for i in np.flatnonzero(keep)]


@dataclass(frozen=True)
class StepResponses:
    """Residual responses (I - S) u_j of the smoother to unit steps u_j = 1[frames >= j].

    Any segment's indicator is a difference of two steps, e_[a, b) = u_a - u_b, so its
    residual response is h_a - h_b: one local solve per distinct edge frame serves every
    candidate segment between those edges (instead of one solve per segment). The smoother
    reproduces constants, so h_j dies out within a few smoothing lengths of j and is zero for
    j = 0 and j = N; each is solved on a window of ``reach + pad`` frames either side of j and
    taken as zero outside it.

    Attributes
    ----------
    edges : ndarray of int, shape (E,)
        Sorted edge frames j (0 <= j <= N).
    start : ndarray of int, shape (E,)
        First frame of each window.
    h : ndarray, shape (E, L)
        (I - S) u_j on the window's frames (dimensionless).
    cum : ndarray, shape (E, L + 1)
        Cumulative sums of w * h along each window (for sums over frame ranges).
    """

    edges: np.ndarray
    start: np.ndarray
    h: np.ndarray
    cum: np.ndarray

    def rows(self, frames: np.ndarray) -> np.ndarray:
        """Row of each edge frame in ``frames`` (all must be edges)."""
        return np.searchsorted(self.edges, frames)

    def at(self, rows: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """h of ``rows`` at absolute ``frames`` (0 outside their windows)."""
        length = self.h.shape[1]
        rel = frames - self.start[rows]
        inside = (rel >= 0) & (rel < length)
        return np.where(inside, self.h[rows, np.clip(rel, 0, length - 1)], 0.0)

    def weighted_sum(self, rows: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """sum over frames a..b-1 of w * h of ``rows`` (the part inside their windows)."""
        length = self.h.shape[1]
        lo = np.clip(a - self.start[rows], 0, length)
        hi = np.clip(b - self.start[rows], 0, length)
        return self.cum[rows, hi] - self.cum[rows, lo]


def step_responses(
    edges: np.ndarray, weights: np.ndarray, lam: np.ndarray, reach: int, pad: int
) -> StepResponses:
    """:class:`StepResponses` for the given edge frames.

    Parameters
    ----------
    edges : array of int
        Edge frames (any order, repeats allowed), 0 <= j <= N.
    weights : ndarray, shape (N,)
    lam : ndarray, shape (N - 1,)
        Smoothing of each interval (see :mod:`mocap_clean.core.smoother`).
    reach : int
        Frames either side of an edge where its response is needed: where it has not died
        out (a few smoothing lengths; beyond, it is taken as zero).
    pad : int
        Further frames of context, so the window's own ends do not matter there.
    """
    n = len(weights)
    edges = np.unique(np.asarray(edges, dtype=np.int64))
    length = int(min(n, 2 * (reach + pad) + 2))
    start = np.clip(edges - reach - pad - 1, 0, n - length)
    h = np.zeros((len(edges), length))
    inner = np.flatnonzero((edges > 0) & (edges < n))  # u_0 = 1 and u_N = 0: h = 0 exactly
    # a window's response depends only on its weights, its smoothing and where the edge
    # lies in it: windows alike solve to the same bits (every operation of the solve is
    # elementwise over windows), so each distinct one is solved once - with one smoothing
    # over the take (the first rounds) nearly all windows are alike
    frames = start[inner, None] + np.arange(length)[None, :]

    def bits(v: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(v, dtype=np.float64).view(np.int64)

    alike = np.concatenate(
        [(edges[inner] - start[inner])[:, None], bits(weights[frames]), bits(lam[frames[:, :-1]])],
        axis=1,
    )
    # rows grouped by a hash (wrapping integer arithmetic), then checked bit for bit
    mix = np.random.default_rng(0).integers(1, 2**62, alike.shape[1], dtype=np.int64)
    _, first, twin = np.unique((alike * mix).sum(axis=1), return_index=True, return_inverse=True)
    twin = first[twin.ravel()]
    twin = np.where(np.all(alike == alike[twin], axis=1), twin, np.arange(len(inner)))
    distinct = inner[np.unique(twin)]
    same = inner[twin]  # each inner row's distinct twin
    keys = {}
    if _memo.active() is not None:
        keys = {
            int(i): _response_key(edges[i] - start[i], start[i], length, weights, lam)
            for i in distinct
        }
    todo = _kept_responses(distinct, keys, h)
    for lo in range(0, len(todo), _BATCH):
        sl = todo[lo : lo + _BATCH]
        frames = start[sl, None] + np.arange(length)[None, :]
        u = (frames >= edges[sl, None]).astype(float)
        # steps are O(1): the one-step solve is accurate enough for a significance test
        su = smooth(u[:, :, None], weights[frames], lam[frames[:, :-1]], precise=False)
        h[sl] = u - su[:, :, 0, 0]
        _keep_responses(sl, keys, h)
    h[inner] = h[same]
    w = weights[start[:, None] + np.arange(length)[None, :]]
    cum = np.zeros((len(edges), length + 1))
    np.cumsum(w * h, axis=1, out=cum[:, 1:])
    return StepResponses(edges, start, h, cum)


def _response_key(rel: int, start: int, length: int, weights, lam) -> bytes:
    """Digest of what a windowed step response depends on: the edge's place ``rel`` in the
    window and the window's weights and smoothing."""
    w = weights[start : start + length]
    return _memo.digest("step_response", int(rel), w, lam[start : start + length - 1])


def _kept_responses(rows, key_of: dict, h) -> np.ndarray:
    """The ``rows`` still to solve: those an active memo holds (a redo with another Min Pop:
    the same windows around other candidates) are written into ``h``."""
    memo = _memo.active()
    if memo is None or not len(rows):
        return rows
    todo = []
    for i in rows:
        hit = memo.lookup(key_of[int(i)])
        if hit is None:
            todo.append(i)
        else:
            h[i] = hit
    return np.array(todo, dtype=rows.dtype)


def _keep_responses(rows, key_of: dict, h) -> None:
    memo = _memo.active()
    if memo is not None:
        for i in rows:
            memo.store(key_of[int(i)], h[i])


def segment_gram(spans: np.ndarray, resp: StepResponses) -> np.ndarray:
    """G[i, j] = e_i^T W (I - S) e_j for segment indicators e_i, shape (K, K), symmetric.

    ``resp`` must hold the responses of every span's two edges.
    """
    spans = np.asarray(spans, dtype=np.int64).reshape(-1, 2)
    a, b = spans[:, 0], spans[:, 1]
    ra, rb = resp.rows(a), resp.rows(b)
    # out[i, j]: segment i's frames against segment j's response h_{a_j} - h_{b_j}
    ai, bi = a[:, None], b[:, None]
    out = resp.weighted_sum(ra[None, :], ai, bi) - resp.weighted_sum(rb[None, :], ai, bi)
    return 0.5 * (out + out.T)


def score_segments(
    candidates: np.ndarray,
    weighted_resid: np.ndarray,
    resp: StepResponses,
    r: float,
    steps: np.ndarray,
    hits: np.ndarray | None = None,
    data: tuple[np.ndarray, np.ndarray, float] | None = None,
    compounds: list | None = None,
    compound_min: float = 0.0,
    part_min: tuple[float, float] = (0.0, 0.0),
) -> list[tuple[int, int, np.ndarray, float]]:
    """GLS offset and chi-square (3 dof) of every candidate segment that is step-shaped.

    Parameters
    ----------
    candidates : ndarray of int, shape (K, 2)
        (start, stop) of each candidate.
    weighted_resid : ndarray, shape (N, 3)
        w * (observation - smooth fit), m.
    resp : StepResponses
        Responses of every candidate's edges.
    r : float
        Noise variance per axis, m^2.
    steps : ndarray, shape (N, 3)
        Residual steps (:func:`residual_steps`).
    hits : ndarray of int, optional
        Sorted frames of the large residual steps (the candidates' edges); none of them may
        lie inside a segment with a step there that its offset does not explain (two swaps
        are not one segment from the first's start to the second's).
    data : (observations (N, 3) m, usable (N,) bool, noise sigma m), optional
        When given, the observations themselves must jump at each edge: their second
        difference there (out of the motion before ``start``, back onto the motion after
        ``stop``) carries at least a quarter of the offset, less three of its noise
        deviations. Where the fit rounds off a real step in the motion (a keyed jump, a
        marker re-attached for good), the frames next to the step look displaced against the
        fit, but nothing happens in the data at their other end.
    compounds : list, optional
        When given, candidates with a large step inside them that their offset does not
        explain are tested again as compound events (a pop or a swap inside a swap, swaps
        chained or overlapping): split at their large steps into parts with one offset each,
        fitted jointly (:func:`_compound`). Those the joint model explains are appended as
        (start, stop, parts, chi2): parts a list of (start, stop, offset (3,) m, chi2 of
        that offset), chi2 the candidate's as one segment (its rank among the others).
    compound_min : float
        Candidates whose chi-square as one segment is below this are not tried as compounds
        (every part must be significant; a span that is not, as a whole, rarely has parts
        that are - and the test is the costly part of a round). It is also the chi-square
        every part's offset needs: compounds with a weaker part are not returned.
    part_min : (float, float)
        Smallest offset of a one-frame part and of a longer one, m: compounds with a smaller
        part are not returned (:func:`select_segments` would not take them whole).

    Returns
    -------
    list of (start, stop, offset (3,) m, chi2)

    Notes
    -----
    A segment displaced by delta leaves the residual (h_a - h_b) delta: near a take's end,
    or where the smoothing is light, the fit follows part of the offset and the residual
    jumps by only a fraction of it, and with light smoothing the residual rings around the
    edges. Each edge must jump (out at ``start``, back at ``stop``) by at least half of what
    the offset predicts there, so a noise step far from a real swap cannot borrow that swap's
    significance; and next to an edge, no step the offset does not explain may undo half of
    it (a one-frame spike: out and straight back).
    """
    if len(candidates) == 0:
        return []
    n = len(weighted_resid)
    cand = np.asarray(candidates, dtype=np.int64)
    a, b = cand[:, 0], cand[:, 1]
    ra, rb = resp.rows(a), resp.rows(b)
    g = resp.weighted_sum(ra, a, b) - resp.weighted_sum(rb, a, b)
    cw = np.concatenate([np.zeros((1, 3)), np.cumsum(weighted_resid, axis=0)])
    total = cw[b] - cw[a]
    ok = g > 1e-9
    delta = total / np.where(ok, g, 1.0)[:, None]
    size = np.linalg.norm(delta, axis=1)
    unit = delta / np.maximum(size, 1e-300)[:, None]

    def u(k: np.ndarray) -> np.ndarray:  # the segment's residual response at frames k
        return resp.at(ra, k) - resp.at(rb, k)

    def along(k: np.ndarray) -> np.ndarray:  # residual step into frame k along the offset
        ext = np.concatenate([steps, np.zeros((1, 3))])
        return np.sum(ext[np.clip(k, 0, n)] * unit, axis=1)

    def unexplained(k: np.ndarray) -> np.ndarray:  # the step at k less the offset's own
        k = np.clip(k, 1, n - 1)
        return along(k) - size * (u(k) - u(k - 1))

    inner_a, inner_b = a > 0, b < n
    half_out = 0.5 * size * (u(a) - u(np.maximum(a - 1, 0)))
    half_back = 0.5 * size * (u(b - 1) - u(np.minimum(b, n - 1)))
    ok &= ~inner_a | (along(a) >= half_out)
    ok &= ~inner_b | (-along(b) >= half_back)
    long_ = b - a >= 2
    ok &= ~(inner_a & long_) | (-unexplained(a + 1) < half_out)  # the jump out stays out
    ok &= ~(inner_a & (a >= 2)) | (-unexplained(a - 1) < half_out)  # not a spike's return
    ok &= ~(inner_b & long_) | (unexplained(b - 1) < half_back)
    ok &= ~(inner_b & (b + 1 < n)) | (unexplained(b + 1) < half_back)
    splits: dict[int, np.ndarray] = {}
    if hits is not None and len(hits):
        bad, splits = _step_inside(
            hits, a, b, n, g > 1e-9, resp, ra, rb, steps, unit, size, half_out, half_back
        )
        ok &= ~bad
    if data is not None:
        ok &= _data_jumps(data, a, b, n, unit, size)
    chi2 = np.sum(total * total, axis=1) / (np.where(ok, g, 1.0) * r)
    out = [(int(a[i]), int(b[i]), delta[i], float(chi2[i])) for i in np.flatnonzero(ok)]
    if compounds is not None and splits:
        # ranked as one segment over the span: more parts fit better, which is no evidence
        rank = np.sum(total * total, axis=1) / (np.where(g > 1e-9, g, 1.0) * r)
        order = sorted(splits, key=lambda i: -rank[i])
        tries = [i for i in order[:_MAX_COMPOUNDS] if rank[i] >= compound_min]
        found = _compounds(
            a[tries],
            b[tries],
            [_largest_steps(splits[i], steps) for i in tries],
            cw,
            resp,
            r,
            steps,
            data,
            compound_min,
            part_min,
        )
        new = []
        for i, f in zip(tries, found, strict=True):
            if f is not None:
                # the evidence for the event as its parts explain it: their joint fit, each
                # part past the first paid for at the acceptance level
                joint = sum(float((cw[t] - cw[s]) @ d) for s, t, d, _ in f[2]) / r
                new.append((*f, float(rank[i]), joint - (len(f[2]) - 1) * compound_min))
        # ranked as one segment over the span (more parts fit better, which is no
        # evidence), but above the compounds inside its span that it explains better: the
        # first, dragged fits make a short piece of a long event look strong (a swap inside
        # a swap, with the outer one's start), and once it is repaired alone the outer
        # swap's remains lie beside a bridged gap, where they pass for motion
        for s_, t_, parts, one, joint in new:
            beat = [
                c[3]
                for c in new
                if s_ <= c[0] and c[1] <= t_ and (c[0], c[1]) != (s_, t_) and c[4] < joint
            ]
            compounds.append((s_, t_, parts, max([one] + [c * (1.0 + 1e-9) for c in beat])))
    return out


#: Most large steps inside one compound event, and most compounds tested per round.
_MAX_SPLITS = 8
_MAX_COMPOUNDS = 300
#: A split must change the offset as significantly as a candidate edge is a step (3 dof).
_SPLIT_CHI2 = chi2_3dof_quantile(1e-2)


def _largest_steps(ks: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """The :data:`_MAX_SPLITS` largest residual steps of ``ks`` (sorted frames), in order.

    A long compound event (two swaps overlapping, a pop inside) drags the first fits, and
    the drag adds steps of its own next to each real one: at 24 fps a 27-frame event can
    hold a dozen. The real changes of offset are the largest steps; the pruning of
    :func:`_compounds` drops the ones that change nothing.
    """
    if len(ks) <= _MAX_SPLITS:
        return ks
    size = np.linalg.norm(steps[ks], axis=1)
    return np.sort(ks[np.argsort(-size, kind="stable")[:_MAX_SPLITS]])


def _compound(
    a: int,
    b: int,
    ks: np.ndarray,
    cw: np.ndarray,
    resp: StepResponses,
    r: float,
    steps: np.ndarray,
    data: tuple[np.ndarray, np.ndarray, float] | None,
) -> tuple[int, int, list] | None:
    """[a, b) as parts split at frames ``ks``, each with its own offset, fitted jointly.

    The splits are pruned, weakest first, until each changes the offset significantly
    (:data:`_SPLIT_CHI2`, from the joint covariance) and the data jump there too (as at a
    segment's edge, :func:`_data_jumps`); none left: not a compound. One candidate of
    :func:`_compounds`, which tries many at once.

    Parameters
    ----------
    a, b : int
        The span, frames a..b-1.
    ks : array of int
        Sorted frames of the large residual steps inside it (a < k < b).
    cw : ndarray, shape (N + 1, 3)
        Cumulative sums of w * residual, m.
    resp, r, steps, data
        As for :func:`score_segments`.

    Returns
    -------
    (a, b, parts) or None
        parts: list of (start, stop, offset (3,) m, chi2 of that offset from the joint
        covariance, 3 dof). None where the joint model does not explain the event: the outer
        edges must jump (out at ``a``, back at ``b``) by half of what the joint offsets
        predict there, no large step at a split or next to the outer edges may go
        unexplained by half of the smaller edge jump, and the data must jump at both ends.
    """
    return _compounds(np.array([a]), np.array([b]), [np.asarray(ks)], cw, resp, r, steps, data)[0]


def _compounds(
    a: np.ndarray,
    b: np.ndarray,
    ks: list[np.ndarray],
    cw: np.ndarray,
    resp: StepResponses,
    r: float,
    steps: np.ndarray,
    data: tuple[np.ndarray, np.ndarray, float] | None,
    chi2_min: float = 0.0,
    part_min: tuple[float, float] = (0.0, 0.0),
) -> list[tuple[int, int, list] | None]:
    """:func:`_compound` of K candidates (a[i], b[i], ks[i]) at once, in their order; those
    with a part whose offset's chi-square is below ``chi2_min`` or whose size is below
    ``part_min`` (one frame, longer; m) come back as None before the checks (most
    compounds of a round; :func:`select_segments` takes a compound only whole).

    The pruning runs in lockstep: each pass fits every candidate still pruning with its
    splits left, grouped by their number (one stacked pseudo-inverse per group), and drops
    each one's weakest split; the checks of the converged ones are elementwise over
    candidates. (One at a time, a try cost ~0.7 ms of small-array overhead and a round
    tried hundreds.)
    """
    k_ = len(a)
    out: list[tuple[int, int, list] | None] = [None] * k_
    if k_ == 0:
        return out
    n = len(steps)
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    m_ = max(len(k) for k in ks)
    split = np.zeros((k_, max(m_, 1)), dtype=np.int64)
    active = np.zeros(split.shape, bool)
    for i, k in enumerate(ks):
        split[i, : len(k)] = k
        active[i, : len(k)] = True
    live = active.any(axis=1)  # still pruning
    # converged: (candidate indices, edges (G, m + 1), delta (G, m, 3), diag(inv) (G, m))
    done: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    count = active.sum(axis=1)
    # a pass prunes one split: from the most splits down, each level takes the candidates
    # that start there and those pruned down to it
    for m in range(int(count.max()), 0, -1):
        sel = np.flatnonzero(live & (count == m))
        if len(sel):
            # the splits left, in order (active ones first, stable)
            order = np.argsort(~active[sel], axis=1, kind="stable")[:, :m]
            col = np.take_along_axis(np.arange(split.shape[1])[None, :], order, axis=1)
            inner = split[sel[:, None], col]
            edges = np.concatenate([a[sel, None], inner, b[sel, None]], axis=1)
            pa, pb = edges[:, :-1], edges[:, 1:]  # (G, m + 1) parts
            ra, rb = resp.rows(pa), resp.rows(pb)
            gram = resp.weighted_sum(ra[:, None, :], pa[:, :, None], pb[:, :, None])
            gram -= resp.weighted_sum(rb[:, None, :], pa[:, :, None], pb[:, :, None])
            gram = 0.5 * (gram + np.swapaxes(gram, 1, 2))
            rhs = cw[pb] - cw[pa]  # (G, m + 1, 3)
            inv = np.linalg.pinv(gram, rcond=1e-10)
            delta = inv @ rhs
            dg = np.diagonal(inv, axis1=1, axis2=2)
            bad = np.any(dg * r <= 0, axis=1)
            live[sel[bad]] = False
            # every split must be a real change of offset: significant (3 dof, the
            # compound's own false-alarm level: that of the candidate steps) and a jump in
            # the data
            dd = delta[:, 1:] - delta[:, :-1]
            dvar = r * (dg[:, 1:] + dg[:, :-1] - 2.0 * np.diagonal(inv, 1, axis1=1, axis2=2))
            dchi = np.sum(dd * dd, axis=2) / np.maximum(dvar, 1e-300)
            dsize = np.linalg.norm(dd, axis=2)
            if data is not None:
                units = dd / dsize[:, :, None].clip(1e-300)
                flat = inner.ravel()
                jump = _data_jumps(
                    data, flat, np.full(len(flat), n), n, units.reshape(-1, 3), dsize.ravel()
                ).reshape(inner.shape)
                dchi = np.where(jump, dchi, 0.0)
            weakest = np.argmin(dchi, axis=1)
            strong = dchi[np.arange(len(sel)), weakest] >= _SPLIT_CHI2
            conv = strong & ~bad
            if conv.any():
                done.append((sel[conv], edges[conv], delta[conv], dg[conv]))
            live[sel[conv]] = False
            prune = ~strong & ~bad
            active[sel[prune], col[prune, weakest[prune]]] = False
            count[sel[prune]] -= 1
            live[sel[prune]] &= m > 1  # none left: not a compound
    for m in sorted({d[1].shape[1] for d in done}):  # checked by number of edges
        group = [d for d in done if d[1].shape[1] == m]
        sel, edges, delta, dg = (np.concatenate([d[i] for d in group]) for i in range(4))
        chi2 = np.sum(delta * delta, axis=2) / (dg * r)
        need = np.where(edges[:, 1:] - edges[:, :-1] == 1, part_min[0], part_min[1])
        strong = np.all((chi2 >= chi2_min) & (np.sqrt(np.sum(delta * delta, axis=2)) >= need), 1)
        if strong.any():
            _compound_checks(
                sel[strong], edges[strong], delta[strong], dg[strong], resp, r, steps, data, n, out
            )
    return out


def _compound_checks(sel, edges, delta, dg, resp, r, steps, data, n, out) -> None:
    """The checks of :func:`_compound` on converged fits of G candidates with the same number
    of parts; writes the accepted ones into ``out`` at ``sel``."""
    g_ = len(sel)
    a, b, ks = edges[:, 0], edges[:, -1], edges[:, 1:-1]
    pa, pb = edges[:, :-1], edges[:, 1:]
    ra, rb = resp.rows(pa), resp.rows(pb)
    # the residual step into each frame that matters, as the joint offsets predict it
    frames = np.concatenate(
        [np.stack([a, b, a - 1, a + 1, b - 1, b + 1], axis=1), ks], axis=1
    ).clip(1, n - 1)  # (G, F)

    def response(f: np.ndarray) -> np.ndarray:  # (G, F, parts)
        return resp.at(ra[:, None, :], f[:, :, None]) - resp.at(rb[:, None, :], f[:, :, None])

    pred = (response(frames) - response(frames - 1)) @ delta  # (G, F, 3)
    extra = steps[frames] - pred  # what the offsets leave unexplained
    size = np.linalg.norm(pred[:, :2], axis=2)  # predicted jumps at a and b
    unit = pred[:, :2] / np.maximum(size, 1e-300)[:, :, None]
    inner = np.stack([(a > 0) & (a < n), (b > 0) & (b < n)], axis=1)
    ends = np.stack([a, b], axis=1).clip(0, n - 1)
    jumped = np.sum(steps[ends] * unit, axis=2) >= 0.5 * size
    ok = np.all(~inner | jumped, axis=1) & inner.any(axis=1)
    limit = 0.5 * np.min(np.where(inner, size, np.inf), axis=1)
    ok &= np.all(np.linalg.norm(extra[:, 6:], axis=2) < limit[:, None], axis=1)
    # next to an edge, nothing may undo half of its jump
    for side, e in ((0, a), (1, b)):
        for j, k in ((2 + 2 * side, e - 1), (3 + 2 * side, e + 1)):
            undo = -np.sum(extra[:, j] * unit[:, side], axis=1) >= 0.5 * size[:, side]
            ok &= ~(inner[:, side] & (k >= 1) & (k < n) & undo)
    if data is not None:
        # out at a with the first part's offset, back at b with the last one's
        for d, lo, hi in ((delta[:, 0], a, np.full(g_, n)), (delta[:, -1], np.zeros_like(b), b)):
            s = np.linalg.norm(d, axis=1)
            ok &= _data_jumps(data, lo, hi, n, d / np.maximum(s, 1e-300)[:, None], s)
    chi2 = np.sum(delta * delta, axis=2) / (dg * r)
    for i in np.flatnonzero(ok):
        parts = [
            (int(s), int(t), delta[i, j], float(chi2[i, j]))
            for j, (s, t) in enumerate(zip(pa[i], pb[i], strict=True))
        ]
        out[sel[i]] = (int(a[i]), int(b[i]), parts)


def _data_jumps(data, a, b, n, unit, size) -> np.ndarray:
    """Candidates whose observations jump out at ``a`` and back at ``b`` (see score_segments)."""
    obs, usable, sigma = data
    need = 0.25 * size - 3.0 * np.sqrt(6.0) * sigma  # sd of a second difference: sqrt(6) sigma
    ok = np.ones(len(a), bool)
    # out at a: against the motion just before it; back at b: against the motion just after
    k = np.clip(a, 2, n - 1)
    have = (a >= 2) & usable[k] & usable[k - 1] & usable[k - 2]
    d2 = obs[k] - 2.0 * obs[k - 1] + obs[k - 2]
    ok &= ~have | (np.sum(d2 * unit, axis=1) >= need)
    k = np.clip(b, 1, n - 2)
    have = (b <= n - 2) & usable[k - 1] & usable[k] & usable[k + 1]
    d2 = obs[k - 1] - 2.0 * obs[k] + obs[k + 1]
    ok &= ~have | (np.sum(d2 * unit, axis=1) >= need)
    return ok


def _step_inside(hits, a, b, n, ok, resp, ra, rb, steps, unit, size, half_out, half_back):
    """Candidates with a large step inside them (a < k < b) that their offset does not
    explain by half of its edge jump, (K,) bool, and those steps' frames (candidate index ->
    sorted frames)."""
    lo = np.searchsorted(hits, a + 1)
    hi = np.searchsorted(hits, b - 1, side="right")
    count = np.where(ok, np.maximum(hi - lo, 0), 0)
    bad = np.zeros(len(a), bool)
    if not count.any():
        return bad, {}
    cand = np.repeat(np.arange(len(a)), count)
    offs = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    k = hits[lo[cand] + offs]
    expect = size[cand] * (
        resp.at(ra[cand], k)
        - resp.at(rb[cand], k)
        - resp.at(ra[cand], k - 1)
        + resp.at(rb[cand], k - 1)
    )
    extra = np.abs(np.sum(steps[k] * unit[cand], axis=1) - expect)
    edge = np.where(a[cand] > 0, half_out[cand], half_back[cand])
    edge = np.where(b[cand] < n, np.minimum(edge, half_back[cand]), edge)
    unexplained = extra >= edge
    np.logical_or.at(bad, cand, unexplained)
    splits: dict[int, np.ndarray] = {}
    first = np.cumsum(count) - count  # each candidate's steps are k[first : first + count]
    for i in np.unique(cand[unexplained]):
        # split at every large step inside, not only the unexplained ones: the single
        # offset is a blend of the parts', so which steps it explains says little
        splits[int(i)] = k[first[i] : first[i] + count[i]]
    return bad, splits


def profile_neighbours(
    tested: list[tuple[int, int, np.ndarray, float]],
    kept: np.ndarray,
    resp: StepResponses,
    weighted_resid: np.ndarray,
    r: float,
    reach: int,
) -> list[tuple[int, int, np.ndarray, float]]:
    """Offsets and chi-squares of ``tested`` with the accepted kept segments near each refit
    with it (the joint GLS: their offsets free, not held at their current values).

    A pop next to a repaired swap (on its edge, or just after it) shares frames of the fit
    with it: held fixed, the swap's offset keeps the part of the pop it absorbed and the pop
    looks smaller and less significant than it is. With the neighbours' offsets free the
    candidate's estimate is (t_c - G_ce G_ee^-1 t_e) / (G_cc - G_ce G_ee^-1 G_ec), its
    information the denominator: the score test of adding it to the model as it stands.

    Parameters
    ----------
    tested : list of (start, stop, offset (3,) m, chi2)
        From :func:`score_segments`.
    kept : ndarray of int, shape (K, 2)
        (start, stop) of the accepted segments whose frames keep their offset.
    resp : StepResponses
        Responses of every candidate's and kept segment's edges.
    weighted_resid : ndarray, shape (N, 3)
        w * (observation - smooth fit), m.
    r : float
        Noise variance per axis, m^2.
    reach : int
        Frames apart within which a kept segment counts as a neighbour.
    """
    if len(kept) == 0 or not tested:
        return tested
    kept = np.asarray(kept, dtype=np.int64).reshape(-1, 2)
    cw = np.concatenate([np.zeros((1, 3)), np.cumsum(weighted_resid, axis=0)])
    out = list(tested)
    a = np.array([t[0] for t in tested], dtype=np.int64)
    b = np.array([t[1] for t in tested], dtype=np.int64)
    near = (kept[None, :, 0] < b[:, None] + reach) & (a[:, None] < kept[None, :, 1] + reach)
    near &= ~((kept[None, :, 0] == a[:, None]) & (kept[None, :, 1] == b[:, None]))
    count = near.sum(axis=1)
    # by number of neighbours: one stacked solve per group (the same algebra per candidate)
    for q in np.unique(count[count > 0]):
        sel = np.flatnonzero(count == q)
        nb = np.argsort(~near[sel], axis=1, kind="stable")[:, :q]  # the neighbours, in order
        sa = np.concatenate([a[sel, None], kept[nb, 0]], axis=1)  # (G, 1 + q) spans
        sb = np.concatenate([b[sel, None], kept[nb, 1]], axis=1)
        ra, rb = resp.rows(sa), resp.rows(sb)
        gram = resp.weighted_sum(ra[:, None, :], sa[:, :, None], sb[:, :, None])
        gram -= resp.weighted_sum(rb[:, None, :], sa[:, :, None], sb[:, :, None])
        gram = 0.5 * (gram + np.swapaxes(gram, 1, 2))
        rhs = cw[sb] - cw[sa]  # (G, 1 + q, 3)
        g_ee = np.linalg.pinv(gram[:, 1:, 1:], rcond=1e-10)
        g_ce = gram[:, :1, 1:] @ g_ee  # (G, 1, q)
        info = gram[:, 0, 0] - (g_ce @ gram[:, 1:, :1])[:, 0, 0]
        t = rhs[:, 0] - (g_ce @ rhs[:, 1:])[:, 0]
        for j, i in enumerate(sel):
            if info[j] > 1e-9:
                out[i] = (int(a[i]), int(b[i]), t[j] / info[j], float(t[j] @ t[j]) / (info[j] * r))
    return out


def drop_holes(
    tested: list[tuple[int, int, np.ndarray, float]],
    resp: StepResponses,
    weighted_resid: np.ndarray,
    r: float,
    chi2_min: float,
) -> list[tuple[int, int, np.ndarray, float]]:
    """``tested`` without the candidates that are the frames between two displaced
    segments (a hole between two swaps).

    Two swaps displaced the same way with a few clean frames between them drag the fit
    toward their offset on both sides of those frames, which then look displaced the other
    way, and by their span can outweigh either swap. Taken first, they leave the two swaps
    and themselves as one displaced stretch longer than any segment searched for, which
    the fit follows as motion. So a candidate that shares both edges with candidates
    displaced against it (a multi-frame one ending at its start, one starting at its stop)
    is fitted jointly with them (the GLS of the three offsets): where it is not
    significant once they are free (chi-square below ``chi2_min``, 3 dof, from the joint
    covariance) and both of them are, it is a hole and is dropped. A real swap between two
    dragged neighbours keeps its offset in the joint fit and theirs vanish.

    Likewise a pop's return looks like the start of a segment displaced the other way (and
    its jump out, right after a segment, like that segment's end): a multi-frame candidate
    with a one-frame candidate displaced against it just before its start or at its stop is
    fitted jointly with it and dropped where it is not significant then.

    Parameters
    ----------
    tested : list of (start, stop, offset (3,) m, chi2)
        From :func:`score_segments` (or :func:`profile_neighbours`).
    resp : StepResponses
        Responses of every candidate's edges.
    weighted_resid : ndarray, shape (N, 3)
        w * (observation - smooth fit), m.
    r : float
        Noise variance per axis, m^2.
    chi2_min : float
        Chi-square (3 dof) a displaced segment needs.
    """
    strong = [t for t in tested if t[1] - t[0] > 1 and t[3] >= chi2_min]
    if not strong:
        return tested
    ends: dict[int, tuple] = {}
    starts: dict[int, tuple] = {}
    for t in strong:  # the most significant neighbour each side
        if t[1] not in ends or t[3] > ends[t[1]][3]:
            ends[t[1]] = t
        if t[0] not in starts or t[3] > starts[t[0]][3]:
            starts[t[0]] = t
    pops = {t[0]: t for t in tested if t[1] - t[0] == 1}
    triples, pairs = [], []
    for i, (a, b, delta, chi2) in enumerate(tested):
        if chi2 < chi2_min:
            continue
        y1, y2 = ends.get(a), starts.get(b)
        if y1 is not None and y2 is not None:
            if float(np.dot(y1[2], delta)) < 0 and float(np.dot(y2[2], delta)) < 0:
                triples.append((i, y1[0], a, b, y2[1]))
        if b - a > 1:
            # a pop's return looks like the start of a segment displaced the other way (and
            # the jump out of a pop right after a segment like its end): a segment that the
            # pop beside it explains, fitted with it, is the pop's
            for p_ in (pops.get(a - 1), pops.get(b)):
                if p_ is not None and float(np.dot(p_[2], delta)) < 0:
                    pairs.append((i, min(p_[0], a), max(p_[1], b), b if p_[0] == b else a))
    gone = set()
    if triples:
        t_ = np.array(triples, dtype=np.int64)
        # (G, 3) spans: before, the candidate, after
        chi2 = _joint_chi2(t_[:, [1, 2, 3]], t_[:, [2, 3, 4]], resp, weighted_resid, r)
        hole = (chi2[:, 1] < chi2_min) & (chi2[:, 0] >= chi2_min) & (chi2[:, 2] >= chi2_min)
        gone |= {int(i) for i in t_[hole, 0]}
    if pairs:
        p_ = np.array(pairs, dtype=np.int64)  # (index, start, stop, the shared edge)
        chi2 = _joint_chi2(p_[:, [1, 3]], p_[:, [3, 2]], resp, weighted_resid, r)
        # which span is the candidate: the first where the pop comes after it
        seg = np.where(p_[:, 1] == np.array([tested[i][0] for i in p_[:, 0]]), 0, 1)
        weak = chi2[np.arange(len(p_)), seg] < chi2_min
        gone |= {int(i) for i in p_[weak, 0]}
    return [t for i, t in enumerate(tested) if i not in gone]


def _joint_chi2(sa, sb, resp, weighted_resid, r) -> np.ndarray:
    """Chi-square (3 dof) of each of G groups of m spans ``sa``..``sb`` (G, m) fitted
    jointly (the GLS of their offsets: estimates and covariance from the joint Gram), (G, m)."""
    cw = np.concatenate([np.zeros((1, 3)), np.cumsum(weighted_resid, axis=0)])
    ra, rb = resp.rows(sa), resp.rows(sb)
    gram = resp.weighted_sum(ra[:, None, :], sa[:, :, None], sb[:, :, None])
    gram -= resp.weighted_sum(rb[:, None, :], sa[:, :, None], sb[:, :, None])
    gram = 0.5 * (gram + np.swapaxes(gram, 1, 2))
    inv = np.linalg.pinv(gram, rcond=1e-10)
    delta = inv @ (cw[sb] - cw[sa])  # (G, m, 3)
    dg = np.diagonal(inv, axis1=1, axis2=2)
    return np.sum(delta * delta, axis=2) / np.maximum(dg * r, 1e-300)


def select_segments(
    tested: list[tuple[int, int, np.ndarray, float]],
    accepted: list[Segment],
    chi2_min: float,
    offset_min: tuple[float, float],
    separation: int,
    n: int,
    end_first: int = 0,
    compounds: list | None = None,
) -> list[Segment]:
    """Greedy choice, most significant first, of segments not accepted yet.

    ``offset_min`` is (one frame, longer segment): the smallest offsets accepted, m. ``n`` is
    the number of frames.

    Segments of up to ``end_first`` frames that run into a take's end go first: at an end
    the fit bends toward a bad frame (a reference pose on frame 0, a cut mid-glitch), so its
    neighbour looks displaced too, and taking the neighbour first would leave the bad frame
    as the anchor of the motion. (Longer end segments compete on significance: next to a
    swap, the frames after it would look displaced too.)

    Segments chosen in one round are at least ``separation`` frames apart: a large offset
    drags the smooth fit, which makes its neighbours look displaced until it is repaired. A
    segment held back for that reason also holds back the weaker candidates near it (they
    are mostly its drag), and they theirs, until the next round.

    ``compounds`` (from :func:`score_segments`) compete on their span's chi-square as one
    segment and are taken whole: every part must be significant and large enough on its
    own; parts already accepted are not added again (the next round's joint offset update
    refits them with the new ones).
    """
    new: list[Segment] = []
    deferred: list[tuple[int, int, int]] = []  # (start, stop, how near it holds others back)

    def at_end(a: int, b: int) -> bool:
        return (a == 0 or b == n) and b - a <= end_first

    def passes(a: int, b: int, delta: np.ndarray, chi2: float) -> bool:
        need = offset_min[0] if b - a == 1 else offset_min[1]
        return chi2 >= chi2_min and math.sqrt(float(np.dot(delta, delta))) >= need

    entries = [(a, b, delta, chi2, None) for a, b, delta, chi2 in tested]
    # (one-frame candidates at a swap's edges are mostly the fit's overshoot there)
    simple = [(a, b) for a, b, delta, chi2 in tested if b - a > 1 and passes(a, b, delta, chi2)]
    for a, b, parts, chi2 in compounds or []:
        # a jump at its end that starts another displaced segment is that one's, not this
        # one's return (nor one at its start another's return): between two swaps the
        # joint offsets of short parts can drift from the first swap's to the second's
        if any(s == b or e == a for s, e in simple):
            continue
        if all(passes(*p) for p in parts):
            entries.append((a, b, None, chi2, parts))
    for a, b, delta, chi2, parts in sorted(entries, key=lambda t: (not at_end(t[0], t[1]), -t[3])):
        if parts is None and not passes(a, b, delta, chi2):
            continue
        # earlier accepted segments may contain new ones (a pop inside a swap) or cross them
        # (two swaps overlapping by a few frames: their offsets add where both hold, and the
        # joint offset update fits them together); segments accepted together may not
        # overlap at all
        if any(a == s.start and b == s.stop for s in accepted):
            continue
        if any(a < s.stop + separation and s.start < b + separation for s in new):
            deferred.append((a, b, separation))
            continue
        if any(a < e + m and s < b + m for s, e, m in deferred):
            deferred.append((a, b, 1))  # and the weaker ones touching it wait with it
            continue
        if parts is None:
            new.append(Segment(a, b, tuple(float(v) for v in delta), chi2))
            continue
        for pa, pb, pd, pc in parts:
            if not any(pa == s.start and pb == s.stop for s in accepted):
                new.append(Segment(pa, pb, tuple(float(v) for v in pd), pc))
    return new


#: The local motion model of :func:`motion_explained`: frames either side of a segment (0.2 s,
#: at least 6) and the degree of its polynomial; frames each side of an edge in the one-sided
#: fits of :func:`_edge_jump`, their degree, and the fraction of the offset the data must jump.
_MOTION_CONTEXT_S = 0.2
_MOTION_DEGREE = 3
_EDGE_FRAMES = 5
_EDGE_DEGREE = 2
_EDGE_JUMP_MIN = 0.75


def motion_explained(
    tested: list[tuple[int, int, np.ndarray, float]],
    obs: np.ndarray,
    usable: np.ndarray,
    r: float,
    chi2_min: float,
    fps: float,
    offset_min: float = 0.0,
) -> list[tuple[int, int, np.ndarray, float]]:
    """``tested`` without the multi-frame candidates that real motion explains better than a
    swap does: the acceleration changing at both edges (a jump's take-off and landing).

    A swap moves the marker by a constant offset: its position jumps at both edges. Fast
    motion (the flight between a jump's take-off and landing) keeps position and velocity
    continuous and changes the acceleration at the edges; a smoothing heavy enough for the
    slower motion around rounds it off, and the residual looks like a plateau. Two local
    checks, both needed to drop a candidate:

    - motion model: over 0.2 s either side, a cubic plus an acceleration step at each edge
      ((t - edge)_+^2 per axis) fits the observations; the candidate's offset added to it is
      not significant (chi-square below ``chi2_min``, 3 dof) and the acceleration steps
      explain more than the offset does (their chi-square given the offset, 6 dof, above the
      offset's given them);
    - edge jumps: the position jump at each edge, from one-sided quadratic fits of the
      frames just outside and just inside extrapolated to the edge (acceleration free on
      both sides), averaged over the two edges along the offset, is under 3/4 of the offset.

    The second alone cannot decide: the candidate's edges are where the residual steps most,
    noise included, so noise often adds to them. The first alone loses real swaps on fast
    motion (a swap over a crouch before a jump): the cubic and the acceleration steps absorb
    much of a long plateau in a short window; but there the data's jumps are the offset's.

    Parameters
    ----------
    tested : list of (start, stop, offset (3,) m, chi2)
    obs : ndarray, shape (N, 3)
        Observations with the accepted segments' offsets removed, m.
    usable : ndarray of bool, shape (N,)
        Frames that take part (bridged segments and missing frames do not).
    r : float
        Noise variance per axis, m^2.
    chi2_min : float
        Chi-square (3 dof) a displaced segment needs.
    fps : float
        Frame rate, Hz.
    offset_min : float
        Smallest offset of a multi-frame segment, m: smaller candidates are not accepted
        anyway and are not checked.
    """
    n = len(obs)
    k = max(6, int(round(_MOTION_CONTEXT_S * fps)))
    which = [
        i
        for i, (a, b, delta, chi2) in enumerate(tested)
        if b - a >= 2 and chi2 >= chi2_min and 0 < a and b < n
        and float(np.dot(delta, delta)) >= offset_min**2
    ]  # fmt: skip
    if not which:
        return tested
    a_ = np.array([tested[i][0] for i in which])
    b_ = np.array([tested[i][1] for i in which])
    delta_ = np.array([tested[i][2] for i in which])
    size_ = np.linalg.norm(delta_, axis=1)
    jump = np.einsum("ij,ij->i", _edge_jumps(obs, usable, a_, b_), delta_) / size_
    gone = set()
    for i, a, b, size, along in zip(which, a_, b_, size_, jump, strict=True):
        if not along < _EDGE_JUMP_MIN * size:  # (nan: a side too short to tell)
            continue
        lo, hi = max(0, a - k), min(n, b + k)
        frames = np.arange(lo, hi)
        m = usable[lo:hi]
        t = (frames - 0.5 * (a + b - 1)) / (0.5 * (hi - lo))
        base = t[:, None] ** np.arange(_MOTION_DEGREE + 1)[None, :]
        seg = ((frames >= a) & (frames < b)).astype(float)[:, None]
        ramp = np.stack([np.maximum(frames - a + 0.5, 0.0), np.maximum(frames - b + 0.5, 0.0)], 1)
        ramp = ramp**2 / (hi - lo) ** 2  # (columns of like size for the solve)
        y = obs[lo:hi][m]
        fits = [np.hstack([base, ramp]), np.hstack([base, seg]), np.hstack([base, seg, ramp])]
        if m.sum() <= fits[2].shape[1] + 2:
            continue
        rss = []
        for x in fits:
            x = x[m]
            beta = np.linalg.lstsq(x, y, rcond=None)[0]
            rss.append(float(np.sum((y - x @ beta) ** 2)) / r)
        offset_given_ramps = rss[0] - rss[2]
        ramps_given_offset = rss[1] - rss[2]
        if offset_given_ramps < chi2_min and ramps_given_offset > offset_given_ramps:
            gone.add(i)
    return [t for i, t in enumerate(tested) if i not in gone]


@functools.lru_cache(maxsize=16)
def _extrapolation(count: int, before: bool) -> np.ndarray:
    """Weights (count,) of a one-sided fit (degree up to :data:`_EDGE_DEGREE`) of ``count``
    consecutive frames ending just before an edge (``before``) or starting at it, for the
    value half a frame from them, at the edge."""
    x = np.arange(count) + 0.5
    x = -x[::-1] if before else x
    deg = min(_EDGE_DEGREE, count - 1)
    return np.linalg.pinv(x[:, None] ** np.arange(deg + 1)[None, :])[0]


def _edge_jumps(obs, usable, a, b) -> np.ndarray:
    """Mean position jump (K, 3) m at the two edges of segments [a, b) (inside minus
    outside, see :func:`_edge_jump`); nan where a side has too few frames."""
    n = len(obs)
    out = np.full((len(a), 3), np.nan)
    bad = np.concatenate([[0], np.cumsum(~usable)])
    e_ = _EDGE_FRAMES
    for i, (s, t) in enumerate(zip(a, b, strict=True)):
        c = min(e_, t - s)
        if s - e_ >= 0 and t + e_ <= n and bad[t + e_] == bad[s - e_]:
            # every frame usable: fixed weights (the usual case)
            out_a = _extrapolation(e_, True) @ obs[s - e_ : s]
            in_a = _extrapolation(c, False) @ obs[s : s + c]
            in_b = _extrapolation(c, True) @ obs[t - c : t]
            out_b = _extrapolation(e_, False) @ obs[t : t + e_]
            out[i] = in_a - out_a + in_b - out_b
            continue
        ja, jb = _edge_jump(obs, usable, s, s, t), _edge_jump(obs, usable, t, s, t)
        if ja is not None and jb is not None:
            out[i] = ja + jb
    return 0.5 * out


def _edge_jump(obs, usable, e, a, b) -> np.ndarray | None:
    """Position jump (3,) m at edge ``e`` of segment [a, b): inside minus outside, each side
    a one-sided quadratic fit of its nearest usable frames extrapolated to e - 1/2; None
    where a side has too few frames."""
    lo = max(0, a - 8 * _EDGE_FRAMES)  # (the nearest usable frames: a window suffices)
    idx = lo + np.flatnonzero(usable[lo : b + 8 * _EDGE_FRAMES])
    inside = idx[(idx >= a) & (idx < b)]
    if e == a:
        outside = idx[idx < a][-_EDGE_FRAMES:]
        inside = inside[:_EDGE_FRAMES]
    else:
        outside = idx[idx >= b][:_EDGE_FRAMES]
        inside = inside[-_EDGE_FRAMES:]
    if len(outside) <= _EDGE_DEGREE or len(inside) == 0:
        return None
    values = []
    for f in (inside, outside):
        deg = min(_EDGE_DEGREE, len(f) - 1)
        x = (f - (e - 0.5))[:, None] ** np.arange(deg + 1)[None, :]
        values.append(np.linalg.lstsq(x, obs[f], rcond=None)[0][0])
    return values[0] - values[1]
