"""The --plot pictures: where a take was corrected, and close-ups where it matters."""

from __future__ import annotations

import os

import numpy as np

from ..take.pipeline import TakeError
from .files import CURRENT_TMP, make_folder, os_error_text, partial_name, publish
from .names import shown


def zoom_windows(correction_mm: np.ndarray, fps: float, count: int = 2) -> list[tuple]:
    """Frame windows worth a close look: the take's start and end (0.5 s each) and around its
    ``count`` largest corrections (0.25 s each, apart from each other), as
    (title, first frame, stop frame)."""
    n = len(correction_mm)
    end = max(4, int(round(0.5 * fps)))
    half = max(2, int(round(0.125 * fps)))
    out = [("start", 0, min(n, end)), ("end", max(0, n - end), n)]
    order = np.argsort(-correction_mm, kind="stable")
    taken: list[int] = []
    for k in order:
        if len(taken) == count or correction_mm[k] <= 0:
            break
        if all(abs(int(k) - t) > 2 * half for t in taken):
            taken.append(int(k))
            lo = max(0, int(k) - half)
            out.append((f"frame {int(k)}: {correction_mm[k]:.1f} mm", lo, min(n, lo + 2 * half)))
    return out


def plot_take(tracks, folder: str, name: str, overwrite: bool = False) -> list[str]:
    """One PNG per bone: the 3-D correction over the whole take, and zoomed raw-vs-clean
    panels at both ends and at the largest corrections (where a 20 mm pop or a bad first
    frame can be seen). ``name`` is the take's path under --out without its suffix. Each
    picture is written whole (:mod:`.files`); without ``overwrite`` never over a file."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return ["--plot: matplotlib is not installed, no plot written (pip install matplotlib)"]
    for bone, raw, clean, _acc, fps in tracks:
        corr = 1e3 * np.linalg.norm(clean - raw, axis=1)
        windows = zoom_windows(corr, fps)
        fig = plt.figure(figsize=(12, 6.5))
        top = fig.add_subplot(2, 1, 1)
        top.plot(np.arange(len(corr)) / fps, corr, color="k", lw=0.8)
        top.set_ylabel("|clean - raw| (mm)")
        top.set_xlabel("time (s)")
        # the names as the messages show them (a non-UTF-8 file name's surrogate escapes
        # cannot be drawn), literally: a '$' in a name is not mathtext
        top.set_title(
            f"{shown(name)}: {shown(bone)}, correction per frame; below: raw dots, clean lines",
            parse_math=False,
        )
        for i, (title, lo, hi) in enumerate(windows):
            ax = fig.add_subplot(2, len(windows), len(windows) + i + 1)
            frames = np.arange(lo, hi)
            for a, c in zip(range(3), ("tab:red", "tab:green", "tab:blue"), strict=True):
                # the clean curve's quadratic trend removed from both: the gross motion of
                # half a second would hide a pop of a few millimetres
                trend = np.polyval(np.polyfit(frames, clean[lo:hi, a], 2), frames)
                ax.plot(frames, 1e3 * (raw[lo:hi, a] - trend), ".", ms=3, color=c, alpha=0.6)
                ax.plot(frames, 1e3 * (clean[lo:hi, a] - trend), color=c, lw=1)
            ax.set_title(title, fontsize=9)
            ax.tick_params(labelsize=7)
            top.axvspan(lo / fps, hi / fps, color="0.9", zorder=0)
        fig.axes[1].set_ylabel("mm (quadratic trend removed)", fontsize=8)
        fig.subplots_adjust(left=0.06, right=0.99, top=0.93, bottom=0.06, hspace=0.35)
        path = os.path.join(folder, f"{name}_{bone.replace(':', '_').replace(os.sep, '_')}.png")
        make_folder(os.path.dirname(path))
        tmp = partial_name(path)
        CURRENT_TMP["plot"] = tmp
        try:
            fig.savefig(tmp, dpi=72, format="png")
            publish(tmp, path, overwrite)
        except OSError as exc:
            raise TakeError(f"cannot write {os_error_text(exc, tmp, path)}") from exc
        finally:
            plt.close(fig)
            CURRENT_TMP.pop("plot", None)
            if os.path.lexists(tmp):
                os.remove(tmp)
    return []
