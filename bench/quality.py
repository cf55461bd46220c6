"""Quality benchmark: the default, the 2016 paper, and standard filters on takes with truth.

    .venv/bin/python bench/quality.py            # full: 60 s takes, 3 seeds (a few minutes)
    .venv/bin/python bench/quality.py --quick    # 20 s takes, 1 seed
    MOCAP_CLEAN_BENCH_QUICK=1 .venv/bin/python bench/quality.py   # smoke: 6 s takes, 1 seed

Prints markdown tables and writes them to bench/out/quality.md (bench/results/ with
--publish), plus a plot of a real take's hip raw vs cleaned (real_take.png there).

Metrics (interior: 1 s trimmed at each end; errors are 3-D Euclidean norms):
position RMSE / max (mm), velocity RMSE (m/s), acceleration RMSE (m/s^2), lag (frames, from
the least-squares fit clean(t) ~ truth(t - lag)), jerk/truth (RMS third difference ratio),
and the share of corrupted frames still more than 3 sigma off (sigma: injected noise per axis).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.signal import butter, filtfilt, savgol_filter

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from benchlib import QUICK, RESULTS, quick, reproduce, take_folder  # noqa: E402
from field import field_cases  # noqa: E402
from synth import corrupt, jog, walk  # noqa: E402

from mocap_clean.core import Params, clean_positions  # noqa: E402
from mocap_clean.take.bvh import read_bvh  # noqa: E402
from mocap_clean.take.units import UNIT_METRES  # noqa: E402


# ----------------------------------------------------------------------------- baselines
def _derivs(pos, fps):
    vel = np.gradient(pos, 1.0 / fps, axis=0)
    return pos, vel, np.gradient(vel, 1.0 / fps, axis=0)


def _fill(y):
    """Baselines need complete data: linear interpolation over NaN rows."""
    if not np.isnan(y).any():
        return y
    good = ~np.isnan(y).any(axis=1)
    f = np.arange(len(y))
    return np.stack([np.interp(f, f[good], y[good, a]) for a in range(3)], axis=1)


def butterworth6(y, fps, sigma):
    b, a = butter(2, 6.0 / (fps / 2.0))  # applied forward and backward: 4th order, zero lag
    return _derivs(filtfilt(b, a, _fill(y), axis=0), fps)


def savgol(y, fps, sigma):
    win = max(5, int(round(0.1 * fps)) | 1)
    yy = _fill(y)
    dt = 1.0 / fps
    return (
        savgol_filter(yy, win, 3, axis=0),
        savgol_filter(yy, win, 3, deriv=1, delta=dt, axis=0),
        savgol_filter(yy, win, 3, deriv=2, delta=dt, axis=0),
    )


def rts(y, fps, sigma, q=300.0):
    """Constant-acceleration Kalman filter + RTS smoother, R = true sigma^2, fixed q."""
    yy = _fill(y)
    dt = 1.0 / fps
    F = np.array([[1, dt, dt * dt / 2], [0, 1, dt], [0, 0, 1]])
    Q = q * np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )
    R = max(sigma, 1e-5) ** 2
    n = len(yy)
    xs = np.zeros((n, 3, 3))  # frame, state, axis
    ps = np.zeros((n, 3, 3))
    xp_all = np.zeros((n, 3, 3))
    pp_all = np.zeros((n, 3, 3))
    x = np.zeros((3, 3))
    x[0] = yy[0]
    P = np.diag([R, 1.0, 100.0])
    for k in range(n):
        if k:
            x = F @ x
            P = F @ P @ F.T + Q
        xp_all[k], pp_all[k] = x, P
        K = P[:, 0] / (P[0, 0] + R)
        x = x + np.outer(K, yy[k] - x[0])
        P = P - np.outer(K, P[0])
        xs[k], ps[k] = x, P
    for k in range(n - 2, -1, -1):
        C = ps[k] @ F.T @ np.linalg.inv(pp_all[k + 1])
        xs[k] = xs[k] + C @ (xs[k + 1] - xp_all[k + 1])
    return xs[:, 0], xs[:, 1], xs[:, 2]


def ours(params):
    def run(y, fps, sigma):
        r = clean_positions(y, fps, params)
        return r.position, r.velocity, r.acceleration

    return run


METHODS = {
    "default": ours(Params()),
    "paper2016": ours(Params.paper2016()),
    "classic_kalman": ours(Params.classic_kalman()),
    "butterworth_6Hz": butterworth6,
    "rts_q300": rts,
    "savgol_0.1s": savgol,
}


# ----------------------------------------------------------------------------- metrics
def metrics(out, truth, fps, sigma, mask):
    pos, vel, acc = out
    tp, tv, ta = truth
    i = slice(int(fps), len(tp) - int(fps))
    e = np.linalg.norm(pos - tp, axis=1)
    ev = np.linalg.norm(vel - tv, axis=1) if tv is not None else None
    ea = np.linalg.norm(acc - ta, axis=1) if ta is not None else None
    m = {
        "pos_rmse_mm": 1e3 * np.sqrt(np.mean(e[i] ** 2)),
        "pos_max_mm": 1e3 * e[i].max(),
        "vel_rmse": np.sqrt(np.mean(ev[i] ** 2)) if tv is not None else np.nan,
        "acc_rmse": np.sqrt(np.mean(ea[i] ** 2)) if ea is not None else np.nan,
    }
    if tv is not None:
        d = (pos - tp)[i]
        v = tv[i]
        m["lag_frames"] = -np.sum(d * v) / max(np.sum(v * v), 1e-30) * fps
    else:
        m["lag_frames"] = np.nan

    def jerk(p):
        return np.sqrt(np.mean(np.sum(np.diff(p[i], 3, axis=0) ** 2, axis=1)))

    m["jerk_ratio"] = jerk(pos) / max(jerk(tp), 1e-30)
    mi = mask.copy()
    mi[: int(fps)] = False
    mi[len(tp) - int(fps) :] = False
    thr = 3.0 * max(sigma, 1e-12)
    m["bad_share"] = float(np.mean(e[mi] > thr)) if mi.any() else np.nan
    return m


# ----------------------------------------------------------------------------- scenarios
def real_takes():
    """(name, hip positions in metres, fps) of the shared real takes (CMU, Eyes JAPAN)."""
    folder = take_folder()
    units = {"scaled_131_01": "M", "05_20-daz": "CM", "eyesjapan_sample": "INCH"}
    out = []
    for f in sorted(folder.glob("*.bvh")):
        if f.stem in ("scaled_131_01", "05_20-daz"):  # same motion as another file
            continue
        b = read_bvh(f)
        cols = b.root_position_columns()
        scale = UNIT_METRES[units.get(f.stem, "CMU")]
        out.append((f.stem, b.data[: quick(None, 480), cols] * scale, round(b.fps)))
    return out


def run_case(y, truth, fps, sigma, mask, methods):
    rows = {}
    for name in methods:
        t0 = time.perf_counter()
        out = METHODS[name](y, fps, sigma)
        m = metrics(out, truth, fps, sigma, mask)
        m["seconds"] = time.perf_counter() - t0
        rows[name] = m
    return rows


def _nanmean(values) -> float:
    """Mean of the values that are not NaN; NaN (without numpy's warning) when none is."""
    values = np.asarray(values, dtype=float)
    return float(np.nanmean(values)) if not np.isnan(values).all() else float("nan")


def mean_rows(list_of_rows):
    keys = list_of_rows[0].keys()
    return {
        k: {mk: _nanmean([r[k][mk] for r in list_of_rows]) for mk in list_of_rows[0][k]}
        for k in keys
    }


def fmt_table(title, rows, raw=None):
    lines = [f"### {title}", ""]
    head = "| method | pos RMSE mm | pos max mm | vel RMSE m/s | acc RMSE m/s² | lag frames | jerk/truth | corrupted > 3σ |"
    lines += [head, "|" + "---|" * 8]
    if raw is not None:
        lines.append(
            f"| raw input | {raw['pos_rmse_mm']:.2f} | {raw['pos_max_mm']:.1f} | | | | | |"
        )
    for k, m in rows.items():
        bad = "" if np.isnan(m["bad_share"]) else f"{100 * m['bad_share']:.1f} %"
        lines.append(
            f"| {k} | {m['pos_rmse_mm']:.2f} | {m['pos_max_mm']:.1f} | {m['vel_rmse']:.4f} | "
            f"{m['acc_rmse']:.3f} | {m['lag_frames']:+.2f} | {m['jerk_ratio']:.2f} | {bad} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="20 s takes, 1 seed")
    args = ap.parse_args(argv)
    seconds = quick(20.0 if args.quick else 60.0, 6.0)
    seeds = [0] if args.quick or QUICK else [0, 1, 2]
    all_methods = list(METHODS)
    out_md = [
        "# Quality benchmark",
        "",
        f"`bench/quality.py{' --quick' if args.quick else ''}`{' (quick mode)' if QUICK else ''}: "
        f"{seconds:.0f} s takes{' (real takes: their first 480 frames)' if QUICK else ''}, seeds {seeds}, "
        "interior metrics (1 s trimmed), 3-D error norms, mean over seeds.",
        "",
    ]

    def synthetic(title, gen, fps, sigma, swaps, pops, drops, methods):
        per_seed, raws = [], []
        for s in seeds:
            rng = np.random.default_rng(1000 + s)
            tp, tv, ta = gen(fps, seconds, rng)
            y, mask = corrupt(tp, fps, rng, sigma, swaps, pops, drops)
            per_seed.append(run_case(y, (tp, tv, ta), fps, sigma, mask, methods))
            raws.append(metrics((y, tv, ta), (tp, tv, ta), fps, sigma, mask))
        raw = {k: float(np.mean([r[k] for r in raws])) for k in raws[0]}
        rows = mean_rows(per_seed)
        txt = fmt_table(title, rows, raw)
        print(txt, flush=True)
        out_md.append(txt)
        return rows, raw

    for fps in (120, 100, 30):
        synthetic(
            f"walk, {fps} fps, σ = 5.2 mm + marker swaps + pops",
            walk,
            fps,
            0.0052,
            20,
            20,
            0,
            all_methods,
        )
    for sigma in (0.0005, 0.002, 0.0052, 0.010):
        synthetic(
            f"walk, 120 fps, σ = {sigma * 1e3:g} mm, noise only",
            walk,
            120,
            sigma,
            0,
            0,
            0,
            all_methods,
        )
    for fps in (120, 30):
        synthetic(
            f"jog 1.5-3 m/s + jumps, {fps} fps, σ = 5.2 mm + swaps + pops",
            jog,
            fps,
            0.0052,
            20,
            20,
            0,
            all_methods,
        )
    synthetic(
        "walk, 120 fps, σ = 5.2 mm + dropouts (holds 0.03-0.3 s)",
        walk,
        120,
        0.0052,
        0,
        0,
        10,
        all_methods,
    )
    synthetic(
        "walk, 120 fps, clean input (no noise, no corruption)", walk, 120, 0.0, 0, 0, 0, ["default"]
    )

    # never worse than raw: default / raw position RMSE over fps x noise, noise only
    grid = ["", "### default / raw position RMSE, walk, noise only (ratio < 1 is better)", ""]
    sigmas = (0.00005, 0.0005, 0.002, 0.0052, 0.010)
    grid.append("| fps | " + " | ".join(f"σ = {s * 1e3:g} mm" for s in sigmas) + " |")
    grid.append("|---|" + "---|" * len(sigmas))
    for fps in (24, 30, 60, 120, 240):
        cells = []
        for sigma in sigmas:
            ratios = []
            for s in seeds:
                rng = np.random.default_rng(2000 + s)
                tp, tv, ta = walk(fps, seconds, rng)
                y, mask = corrupt(tp, fps, rng, sigma, 0, 0, 0)
                r = run_case(y, (tp, tv, ta), fps, sigma, mask, ["default"])["default"]
                raw = metrics((y, tv, ta), (tp, tv, ta), fps, sigma, mask)
                ratios.append(r["pos_rmse_mm"] / raw["pos_rmse_mm"])
            cells.append(f"{np.mean(ratios):.2f}")
        grid.append(f"| {fps} | " + " | ".join(cells) + " |")
    txt = "\n".join(grid) + "\n"
    print(txt, flush=True)
    out_md.append(txt)

    # real takes with injected corruption; truth = the take as captured
    takes = real_takes()
    for fps_label, decim in (("native fps (120; Eyes JAPAN 30)", 1), ("decimated to 30 fps", 4)):
        per_seed = []
        lines = [f"### real takes + σ = 5.2 mm + swaps + pops, {fps_label}", ""]
        lines.append(
            "| take | fps | default pos RMSE mm | paper2016 | butterworth_6Hz | corrupted > 3σ (default) |"
        )
        lines.append("|---|---|---|---|---|---|")
        for name, pos, fps in takes:
            if decim > 1 and fps < 100:
                continue
            p = pos[::decim]
            f = fps / decim
            res = []
            for s in seeds:
                rng = np.random.default_rng(3000 + s)
                y, mask = corrupt(p, f, rng, 0.0052, 20, 20, 0)
                res.append(
                    run_case(
                        y,
                        (p, None, None),
                        f,
                        0.0052,
                        mask,
                        ["default", "paper2016", "butterworth_6Hz"],
                    )
                )
            m = mean_rows(res)
            per_seed.append(m)
            lines.append(
                f"| {name} | {f:g} | {m['default']['pos_rmse_mm']:.2f} | {m['paper2016']['pos_rmse_mm']:.2f} | "
                f"{m['butterworth_6Hz']['pos_rmse_mm']:.2f} | {100 * m['default']['bad_share']:.1f} % |"
            )
        txt = "\n".join(lines) + "\n"
        print(txt, flush=True)
        out_md.append(txt)

    # takes as animators have them (holds, keyed curves, reference poses, duplicated frames,
    # real takes at 24-30 fps): bench/field.py's cases
    field_lines = ["## Field cases (bench/field.py)", ""]
    field_cases(field_lines, 1 if QUICK else 3 if args.quick else 10)
    print("\n".join(field_lines), flush=True)
    out_md += field_lines
    out_md += ["", reproduce(), ""]
    RESULTS.mkdir(parents=True, exist_ok=True)
    if not args.quick:
        (RESULTS / "quality.md").write_text("\n".join(out_md))
    plot_real(takes)
    print(out_md[-2], flush=True)


def plot_real(takes):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plot")
        return
    name, pos, fps = (
        next(t for t in takes if t[0] == "05_20-mb")
        if any(t[0] == "05_20-mb" for t in takes)
        else takes[0]
    )
    rng = np.random.default_rng(7)
    y, _ = corrupt(pos, fps, rng, 0.0052, 20, 20, 0)
    r = clean_positions(y, fps)
    p = clean_positions(y, fps, Params.paper2016())
    t = np.arange(len(pos)) / fps
    fig, ax = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    ax[0].plot(
        t,
        1e3 * (y[:, 1] - pos[:, 1].mean()),
        ".",
        ms=2,
        color="0.6",
        label="raw + injected corruption",
    )
    ax[0].plot(t, 1e3 * (pos[:, 1] - pos[:, 1].mean()), color="k", lw=1, label="captured take")
    ax[0].plot(
        t, 1e3 * (p.position[:, 1] - pos[:, 1].mean()), color="tab:orange", lw=1, label="paper2016"
    )
    ax[0].plot(
        t, 1e3 * (r.position[:, 1] - pos[:, 1].mean()), color="tab:blue", lw=1, label="default"
    )
    ax[0].set_ylabel("hip height (mm, BVH Y)")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].plot(t, r.acceleration[:, 1], color="tab:blue", lw=1, label="default")
    ax[1].plot(t, p.acceleration[:, 1], color="tab:orange", lw=1, label="paper2016")
    ax[1].set_ylabel("vertical acceleration (m/s²)")
    ax[1].set_xlabel("time (s)")
    ax[1].legend(loc="upper right", fontsize=8)
    ax[1].set_ylim(-30, 30)
    fig.suptitle(f"{name}: hip raw vs cleaned")
    fig.tight_layout()
    RESULTS.mkdir(parents=True, exist_ok=True)
    fig.savefig(RESULTS / "real_take.png", dpi=90)
    print(f"plot: {RESULTS / 'real_take.png'}")


if __name__ == "__main__":
    main()
