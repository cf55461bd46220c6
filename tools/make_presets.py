"""Write the bundled preset files (one per core PRESETS entry) from the core's Params.

    .venv/bin/python tools/make_presets.py

tests/blender/test_presets.py fails when the files and the core disagree.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mocap_clean.core import Params  # noqa: E402
from mocap_clean.core.params import PRESETS  # noqa: E402

OUT = ROOT / "mocap_clean" / "blender" / "presets"


def preset_text(preset: str, params: Params) -> str:
    lines = [
        "import bpy",
        "",
        "settings = bpy.context.scene.mocap_clean",
        "",
    ]
    for f in dataclasses.fields(Params):
        value = getattr(params, f.name)
        if f.name == "noise_m":
            lines.append(f"settings.estimate_noise = {value is None}")
            if value is not None:
                lines.append(f"settings.noise_m = {value!r}")
        elif f.name == "outlier_false_alarm":
            # chosen in decades in the panel (an enum whose items are the values' text)
            lines.append(f"settings.{f.name} = {f'{value:.0e}'!r}")
        else:
            lines.append(f"settings.{f.name} = {value!r}")
    # the preset last: each value before it switches the panel's preset to Custom
    lines.append(f"settings.preset = {preset!r}")
    return "\n".join(lines) + "\n"


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for key, (label, _, params) in PRESETS.items():
        (OUT / f"{label}.py").write_text(preset_text(key.upper(), params))


if __name__ == "__main__":
    main()
