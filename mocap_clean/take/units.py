"""Physical units of a take: the known take units and the skeleton-size heuristic.

Pure Python, shared by the Blender side (armatures) and the batch BVH path (files).
"""

from __future__ import annotations

import math

#: Metres per take unit.
UNIT_METRES = {
    "M": 1.0,
    "CM": 0.01,
    "MM": 0.001,
    "INCH": 0.0254,
    "CMU": 0.0254 / 0.45,  # CMU BVH conversions: 1 unit = 1/0.45 inch = 5.644 cm
}
UNIT_LABELS = {"M": "m", "CM": "cm", "MM": "mm", "INCH": "inch", "CMU": "CMU units (5.644 cm)"}
_HUMAN_M = 1.7
#: A person's size, m: auto keeps the default scale inside it (an explicit unit far outside
#: it is questioned: take.pipeline.resolve_unit)
PLAUSIBLE_M = (0.5, 2.6)


def guess_metres_per_unit(size: float, default_scale: float = 1.0) -> tuple[float, str]:
    """Metres per unit for a skeleton ``size`` units across, and a note saying why.

    The default scale is kept when it makes the skeleton human-sized (0.5-2.6 m); otherwise
    the take unit, times a power of ten for imports scaled by 0.01 and the like, that makes it
    closest to 1.7 m.
    """
    if not (size > 0 and math.isfinite(size)):
        return default_scale, "default units (no skeleton to measure)"
    if PLAUSIBLE_M[0] <= size * default_scale <= PLAUSIBLE_M[1]:
        return default_scale, f"default units (skeleton {size * default_scale:.2f} m)"
    best = None
    for power in (0, -1, 1, -2, 2, -3, 3):  # plain units first on ties (m x 1e-2 is cm)
        for key, factor in UNIT_METRES.items():
            f = factor * 10.0**power
            err = abs(math.log(size * f / _HUMAN_M))
            if best is None or err < best[0] - 1e-9:
                best = (err, f, key, power)
    _, f, key, power = best
    label = UNIT_LABELS[key] + (f" x 1e{power}" if power else "")
    return f, f"auto: {label} (skeleton {size:.4g} units, {size * f:.2f} m)"
