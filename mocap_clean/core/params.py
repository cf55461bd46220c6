"""Cleaning parameters: one frozen dataclass, every constant in SI units, described once.

``Params()`` is the recommended default (the robust smoother), ``Params.paper2016()`` the
published wavelet + weak-tracking Kalman method of Feng et al. (2016) exactly, and
``Params.classic_kalman()`` that paper's baseline Kalman filter.

Each field carries its description in ``dataclasses.field(metadata={"info": ParamInfo})``:
label, help text, unit, valid range, the method that uses it and where the panel shows it.
Validation, the batch command's flags, the Blender properties and panels, the bundled presets
and the README's parameter table are all made from that one table (:func:`param_infos`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Literal

Method = Literal["robust", "wavelet_kalman"]

#: Fewest valid frames a take must have (both methods): the smoother's noise estimate and the
#: paper's third-order differences need a handful of samples to mean anything.
MIN_FRAMES = 16

METHODS: tuple[tuple[str, str, str], ...] = (
    ("robust", "Robust", "Self-tuning zero-lag smoother with outlier repair (the default)"),
    ("wavelet_kalman", "Wavelet + Kalman", "The 2016 paper's pipeline"),
)


@dataclass(frozen=True)
class ParamInfo:
    """How one parameter is shown and checked.

    Attributes
    ----------
    label : str
        Short name for panels (fits the sidebar at its default width).
    help : str
        The one description: tooltip, ``--help`` and README.
    unit : str
        SI unit ("m", "s", "m/s", "(m/s^3)^2") or "" for dimensionless / choices; the panel
        shows lengths in mm (:data:`DISPLAY_UNITS`).
    method : str
        "robust", "wavelet_kalman" or "both": which pipeline uses it.
    lo, hi : float or None
        Valid range (inclusive), checked by ``Params``; None for non-numbers.
    advanced : bool
        Shown in the panel's collapsed Advanced sub-panel.
    soft_hi, step, precision : float, int, int
        Slider range, step and shown digits in Blender.
    optional : bool
        ``None`` is allowed and means "estimate it from the take" (spelled ``auto`` on the
        command line, "Estimate Noise" in the panel).
    decades : bool
        A probability chosen in decades in the panel (1e-2 ... 1e-15).
    """

    label: str
    help: str
    unit: str = ""
    method: str = "robust"
    lo: float | None = None
    hi: float | None = None
    advanced: bool = False
    soft_hi: float | None = None
    step: int = 1
    precision: int = 3
    optional: bool = False
    decades: bool = False


#: How the panel shows a parameter stored in an SI unit: SI unit -> (shown unit, shown value
#: per SI unit, Blender UI step). Lengths in mm: the report speaks mm and a take's noise and
#: pops are a few mm ("Min Pop 0.005 m" read as nothing). Stored (presets, scripts, batch)
#: in SI all the same.
DISPLAY_UNITS: dict[str, tuple[str, float, int]] = {"m": ("mm", 1000.0, 10)}


def display_unit(info: ParamInfo) -> tuple[str, float]:
    """(unit shown in the panel, shown value per stored SI value) of a parameter; its own SI
    unit and 1.0 where the panel shows it as stored."""
    unit, scale, _ = DISPLAY_UNITS.get(info.unit, (info.unit, 1.0, info.step))
    return unit, scale


def check_ranges(settings, infos: dict[str, ParamInfo]) -> None:
    """Raise ValueError naming the first field of a settings dataclass (numbers only) that is
    outside its ``ParamInfo`` range."""
    for f in dataclasses.fields(settings):
        info = infos[f.name]
        _check_range(f.name, getattr(settings, f.name), info.lo, info.hi)


def _p(default, info: ParamInfo):
    return field(default=default, metadata={"info": info})


@dataclass(frozen=True)
class Params:
    """Parameters of :func:`mocap_clean.core.clean_positions`.

    Every field is described in its ``ParamInfo`` (``param_infos()``); the README's parameter
    table lists them. ``method="robust"`` (the default) uses the robust fields,
    ``method="wavelet_kalman"`` the 2016 paper's.
    """

    method: Method = _p(
        "robust",
        ParamInfo("Method", "Which pipeline cleans the take", method="both"),
    )
    # robust smoother
    noise_m: float | None = _p(
        None,
        ParamInfo(
            "Noise",
            "White measurement-noise standard deviation of each axis; auto (none given) "
            "estimates it from the take",
            "m",
            lo=1e-7,
            hi=1.0,
            soft_hi=0.05,
            step=1,
            precision=5,
            optional=True,
        ),
    )
    adapt_window_s: float = _p(
        1.0,
        ParamInfo(
            "Adapt",
            "Blocks over which the smoothing is re-estimated, so it stiffens while the "
            "performer stands and follows jumps (0: one smoothing for the whole take)",
            "s",
            lo=0.0,
            hi=60.0,
            advanced=True,
            soft_hi=5.0,
            step=10,
            precision=2,
        ),
    )
    pop_min_offset_m: float = _p(
        0.005,
        ParamInfo(
            "Min Pop",
            "Smallest displacement of a single frame that is repaired as a pop",
            "m",
            lo=0.0,
            hi=10.0,
            soft_hi=0.1,
            step=1,
            precision=4,
        ),
    )
    swap_min_offset_m: float = _p(
        0.010,
        ParamInfo(
            "Min Swap",
            "Smallest displacement of a multi-frame segment that is repaired as a marker "
            "swap (larger than the pop's: a slow few-mm deviation is more likely motion)",
            "m",
            lo=0.0,
            hi=10.0,
            soft_hi=0.1,
            step=1,
            precision=4,
        ),
    )
    outlier_max_segment_s: float = _p(
        1.0,
        ParamInfo(
            "Max Swap",
            "Longest displaced segment (marker swap) searched for",
            "s",
            lo=0.0,
            hi=10.0,
            advanced=True,
            soft_hi=3.0,
            step=10,
            precision=2,
        ),
    )
    outlier_false_alarm: float = _p(
        1e-7,
        ParamInfo(
            "False Alarm",
            "Probability that noise alone is taken for a displaced segment (chi-square "
            "test, 3 dof)",
            lo=1e-15,
            hi=0.01,
            advanced=True,
            decades=True,
        ),
    )
    bridge_max_s: float = _p(
        0.1,
        ParamInfo(
            "Bridge",
            "Displaced segments up to this long are left out and bridged by the motion "
            "model; longer ones keep their frames with one fitted offset each. Also the "
            "longest extrapolation into missing frames at a take's ends",
            "s",
            lo=0.0,
            hi=10.0,
            advanced=True,
            soft_hi=1.0,
            step=1,
            precision=3,
        ),
    )
    holds_are_dropouts: bool = _p(
        True,
        ParamInfo(
            "Holds Are Gaps",
            "Exactly repeated frames inside a noisy take whose end jumps back onto the "
            "motion are dropout fills, treated as missing (holds at the ends are kept)",
            advanced=True,
        ),
    )
    # Feng et al. 2016
    velocity_limit_m_s: float = _p(
        1.5,
        ParamInfo(
            "Speed Limit",
            "V1 of the paper's error-point rejection (inf disables it)",
            "m/s",
            "wavelet_kalman",
            lo=1e-6,
            hi=math.inf,
            soft_hi=10.0,
            step=10,
            precision=3,
        ),
    )
    wavelet: str = _p(
        "db4",
        ParamInfo(
            "Wavelet",
            "PyWavelets discrete wavelet for the acceleration denoising",
            method="wavelet_kalman",
        ),  # fmt: skip
    )
    wavelet_levels: int = _p(
        5,
        ParamInfo(
            "Levels",
            "Wavelet decomposition levels (capped at PyWavelets' maximum for short takes)",
            method="wavelet_kalman",
            lo=1,
            hi=12,
        ),
    )
    wavelet_mode: str = _p(
        "symmetric",
        ParamInfo(
            "Extension", "PyWavelets signal extension mode", method="wavelet_kalman", advanced=True
        ),  # fmt: skip
    )
    threshold_scale: float = _p(
        1.0,
        ParamInfo(
            "Threshold",
            "Multiplier of the universal threshold sigma sqrt(2 ln N)",
            method="wavelet_kalman",
            lo=0.0,
            hi=100.0,
            advanced=True,
            soft_hi=5.0,
            step=10,
        ),
    )
    kalman_jerk_variance: float = _p(
        17.0**2,
        ParamInfo(
            "Jerk Q",
            "Q, variance of the white jerk driving the filter",
            "(m/s^3)^2",
            "wavelet_kalman",
            lo=1e-12,
            hi=1e12,
            advanced=True,
            soft_hi=1e4,
            step=100,
            precision=2,
        ),
    )
    kalman_noise_m: float = _p(
        0.0052,
        ParamInfo(
            "Noise",
            "Standard deviation of the position measurement of the filter (R is its square)",
            "m",
            "wavelet_kalman",
            lo=1e-9,
            hi=10.0,
            soft_hi=0.1,
            step=1,
            precision=5,
        ),
    )
    weak_tracking: float = _p(
        0.1,
        ParamInfo(
            "Beta",
            "Gain factor beta of the weak-tracking filter, in (0, 1]",
            method="wavelet_kalman",
            lo=1e-6,
            hi=1.0,
            soft_hi=1.0,
            step=1,
        ),
    )
    use_wavelet_acceleration: bool = _p(
        True,
        ParamInfo(
            "Wavelet Accel",
            "Substitute the wavelet-denoised acceleration into the state before each "
            "prediction and start from it (the paper's method); off: the classic filter",
            method="wavelet_kalman",
            advanced=True,
        ),
    )

    def __post_init__(self) -> None:
        _check_choice("method", self.method, tuple(m[0] for m in METHODS))
        for f in dataclasses.fields(self):
            info: ParamInfo = f.metadata["info"]
            value = getattr(self, f.name)
            if info.lo is None or (info.optional and value is None):
                continue
            if isinstance(f.default, int) and not isinstance(f.default, bool):
                if (
                    not isinstance(value, int)
                    or isinstance(value, bool)
                    or not (info.lo <= value <= info.hi)
                ):
                    raise ValueError(
                        f"{f.name} must be an integer in [{info.lo:g}, {info.hi:g}], got {value!r}"
                    )
                continue
            _check_range(f.name, value, info.lo, info.hi)
        _check_wavelet(self.wavelet, self.wavelet_mode)

    @classmethod
    def paper2016(cls) -> Params:
        """The published method: V1 1.5 m/s, db4 x 5 levels, Q = 17^2, R = (5.2 mm)^2, beta 0.1."""
        return cls(method="wavelet_kalman")

    @classmethod
    def classic_kalman(cls) -> Params:
        """The paper's baseline: the same filter with beta = 1, no wavelet acceleration."""
        return cls(method="wavelet_kalman", weak_tracking=1.0, use_wavelet_acceleration=False)

    def replace(self, **changes: object) -> Params:
        """Return a copy with ``changes`` applied (validated like the constructor)."""
        return dataclasses.replace(self, **changes)


def _check_range(name: str, value: object, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a number in [{lo:g}, {hi:g}], got {value!r}")
    if not (lo <= value <= hi):  # NaN fails this too
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {value!r}")


def _check_choice(name: str, value: object, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


def _check_wavelet(wavelet: str, mode: str) -> None:
    import pywt

    if wavelet not in pywt.wavelist(kind="discrete"):
        raise ValueError(f"wavelet must be a discrete PyWavelets wavelet name, got {wavelet!r}")
    if mode not in pywt.Modes.modes:
        raise ValueError(f"wavelet_mode must be one of {tuple(pywt.Modes.modes)}, got {mode!r}")


#: The bundled presets, by the one name used everywhere (CLI ``--preset``, panel, files):
#: name -> (label, description, parameters).
PRESETS: dict[str, tuple[str, str, Params]] = {
    "default": ("Default", "Robust zero-lag smoother with pop and marker-swap repair", Params()),
    "paper2016": (
        "Paper 2016",
        "Feng et al. 2016: velocity clamp, wavelet, weak-tracking Kalman",
        Params.paper2016(),
    ),
    "classic_kalman": (
        "Classic Kalman",
        "The 2016 paper's baseline: the same filter, beta 1, no wavelet acceleration",
        Params.classic_kalman(),
    ),
}


def param_infos() -> list[tuple[dataclasses.Field, ParamInfo]]:
    """(field, ParamInfo) of every parameter, in declaration order."""
    return [(f, f.metadata["info"]) for f in dataclasses.fields(Params)]


def parameter_table() -> str:
    """The README's parameter table (markdown), from the one description of each field."""

    def show(value) -> str:
        if value is None:
            return "auto (estimate)"
        if isinstance(value, float):
            return f"{value:g}"
        return str(value)

    paper = Params.paper2016()
    lines = [
        "| field | default | paper2016 | unit | used by | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for f, info in param_infos():
        d, p = getattr(Params(), f.name), getattr(paper, f.name)
        used = {"both": "both", "robust": "default", "wavelet_kalman": "paper2016"}[info.method]
        shown, scale = display_unit(info)
        unit = info.unit if scale == 1.0 else f"{info.unit} (panel: {shown})"
        lines.append(
            f"| `{f.name}` | {show(d)} | "
            f"{'' if info.method == 'robust' else show(p) if p != d else 'same'} | {unit} | "
            f"{used} | {info.help} |"
        )
    return "\n".join(lines) + "\n"
