"""Cleaning parameters: one frozen dataclass, every constant in SI units.

``Params()`` is the recommended default (the robust smoother), ``Params.paper2016()`` the
published wavelet + weak-tracking Kalman method of Feng et al. (2016) exactly, and
``Params.classic_kalman()`` that paper's baseline Kalman filter.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

Method = Literal["robust", "wavelet_kalman"]

#: Fewest valid frames a take must have (both methods): the smoother's noise estimate and the
#: paper's third-order differences need a handful of samples to mean anything.
MIN_FRAMES = 16


@dataclass(frozen=True)
class Params:
    """Parameters of :func:`mocap_clean.core.clean_positions`.

    Fields used by ``method="robust"`` (the default)
    -------------------------------------------------
    noise_m : float or None
        White measurement-noise standard deviation of each axis, m. ``None`` (default)
        estimates it from the take itself.
    adapt_window_s : float
        Length of the blocks over which the smoothing level is re-estimated, s, so the
        smoother is stiff while the performer stands and follows jumps. 0 disables adaptation.
    pop_min_offset_m : float
        Smallest displacement of a single frame that is repaired as a pop, m. Smaller
        deviations are left to the smoother.
    swap_min_offset_m : float
        Smallest displacement of a multi-frame segment that is repaired as a marker swap, m
        (larger than the pop threshold: a slow few-millimetre deviation is more likely motion
        the smoother does not follow than a swap).
    outlier_max_segment_s : float
        Longest displaced segment (marker swap) that is searched for, s.
    outlier_false_alarm : float
        False-alarm probability of the chi-square test (3 dof) that accepts a displaced
        segment; dimensionless, in (0, 0.01].
    bridge_max_s : float
        Displaced segments up to this duration, s, are left out and bridged by the motion
        model; longer ones keep their frames with one fitted 3-D offset each.
    holds_are_dropouts : bool
        Frames that repeat the previous frame exactly on all three axes are treated as
        missing (a dropout fill), unless most of the take repeats (a noise-free take).

    Fields used by ``method="wavelet_kalman"`` (the 2016 paper)
    ------------------------------------------------------------
    velocity_limit_m_s : float
        V1 of the error-point rejection, m/s. ``math.inf`` disables it.
    wavelet : str
        PyWavelets wavelet name for the acceleration denoising.
    wavelet_levels : int
        Decomposition levels (capped at PyWavelets' maximum for short takes).
    wavelet_mode : str
        PyWavelets signal extension mode.
    threshold_scale : float
        Multiplier of the universal threshold sigma * sqrt(2 ln N); dimensionless.
    kalman_jerk_variance : float
        Q, variance of the white jerk driving the filter, (m/s^3)^2.
    kalman_noise_m : float
        Standard deviation of the position measurement, m (R is its square).
    weak_tracking : float
        Gain factor beta of the weak-tracking filter, dimensionless, in (0, 1].
    use_wavelet_acceleration : bool
        Substitute the wavelet-denoised acceleration into the state before each prediction
        and start from it (the paper's method); ``False`` is the classic filter starting
        from zero acceleration.
    """

    method: Method = "robust"
    # robust smoother
    noise_m: float | None = None
    adapt_window_s: float = 1.0
    pop_min_offset_m: float = 0.005
    swap_min_offset_m: float = 0.010
    outlier_max_segment_s: float = 1.0
    outlier_false_alarm: float = 1e-7
    bridge_max_s: float = 0.1
    holds_are_dropouts: bool = True
    # Feng et al. 2016
    velocity_limit_m_s: float = 1.5
    wavelet: str = "db4"
    wavelet_levels: int = 5
    wavelet_mode: str = "symmetric"
    threshold_scale: float = 1.0
    kalman_jerk_variance: float = 17.0**2
    kalman_noise_m: float = 0.0052
    weak_tracking: float = 0.1
    use_wavelet_acceleration: bool = True

    def __post_init__(self) -> None:
        _check_choice("method", self.method, ("robust", "wavelet_kalman"))
        if self.noise_m is not None:
            _check_range("noise_m", self.noise_m, 1e-7, 1.0)
        _check_range("adapt_window_s", self.adapt_window_s, 0.0, 60.0)
        _check_range("pop_min_offset_m", self.pop_min_offset_m, 0.0, 10.0)
        _check_range("swap_min_offset_m", self.swap_min_offset_m, 0.0, 10.0)
        _check_range("outlier_max_segment_s", self.outlier_max_segment_s, 0.0, 10.0)
        _check_range("outlier_false_alarm", self.outlier_false_alarm, 1e-15, 0.01)
        _check_range("bridge_max_s", self.bridge_max_s, 0.0, 10.0)
        _check_range("velocity_limit_m_s", self.velocity_limit_m_s, 1e-6, math.inf)
        _check_wavelet(self.wavelet, self.wavelet_mode)
        if not isinstance(self.wavelet_levels, int) or not 1 <= self.wavelet_levels <= 12:
            raise ValueError(
                f"wavelet_levels must be an integer in [1, 12], got {self.wavelet_levels!r}"
            )
        _check_range("threshold_scale", self.threshold_scale, 0.0, 100.0)
        _check_range("kalman_jerk_variance", self.kalman_jerk_variance, 1e-12, 1e12)
        _check_range("kalman_noise_m", self.kalman_noise_m, 1e-9, 10.0)
        _check_range("weak_tracking", self.weak_tracking, 1e-6, 1.0)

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
