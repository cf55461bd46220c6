"""Build the installable extension: one zip per platform in dist/, with PyWavelets bundled.

    .venv/bin/python tools/build_extension.py        (or: make extension)

1. stage the manifest and the package side by side (tools/stage_extension.py);
2. fetch the PyWavelets wheels the manifest lists (CPython 3.11, four platforms; never numpy,
   which Blender ships) into build/wheels/ (a cache: reused when present, fetched when not);
3. run Blender's own builder (blender_ext.py build --split-platforms, from the bpy wheel);
4. validate the staged folder and every zip with blender_ext.py validate.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from stage_extension import blender_ext, stage  # noqa: E402

CACHE = ROOT / "build" / "wheels"
DIST = ROOT / "dist"
_PLATFORM_TAG = re.compile(r"-(cp\d+)-(cp\d+)-(.+)\.whl$")


def manifest() -> dict:
    return tomllib.loads((ROOT / "blender_manifest.toml").read_text())


def fetch_wheels(wheels: list[str]) -> list[Path]:
    """The listed wheel files, downloaded by pip from the package index when not cached."""
    CACHE.mkdir(parents=True, exist_ok=True)
    out = []
    for rel in wheels:
        name = Path(rel).name
        path = CACHE / name
        if not path.is_file():
            dist, version = name.split("-")[:2]
            py, abi, plat = _PLATFORM_TAG.search(name).groups()
            # a wheel name may carry several platform tags: ask for the last one
            platform = plat.split(".")[-1]
            cmd = [
                sys.executable,
                "-m",
                "pip",
                "download",
                f"{dist}=={version}",
                "--no-deps",
                "--only-binary=:all:",
                "--python-version",
                py[2:3] + "." + py[3:],
                "--implementation",
                "cp",
                "--abi",
                abi,
                "--platform",
                platform,
                "-d",
                str(CACHE),
                "-q",
            ]
            subprocess.run(cmd, check=True)
            if not path.is_file():
                raise SystemExit(f"pip did not produce {name}")
        out.append(path)
    return out


def validate(path: Path) -> None:
    res = subprocess.run(
        [sys.executable, str(blender_ext()), "validate", str(path)], capture_output=True, text=True
    )
    if res.returncode != 0:
        raise SystemExit(f"validation failed for {path}:\n{res.stdout}{res.stderr}")


def build(dist: Path = DIST) -> list[Path]:
    m = manifest()
    staged = stage(ROOT / "build" / "extension")
    (staged / "wheels").mkdir()
    for wheel in fetch_wheels(m.get("wheels", [])):
        shutil.copy2(wheel, staged / "wheels" / wheel.name)
    validate(staged)
    if dist.exists():
        for old in dist.glob(f"{m['id']}-*.zip"):
            old.unlink()
    dist.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [
            sys.executable,
            str(blender_ext()),
            "build",
            "--source-dir",
            str(staged),
            "--output-dir",
            str(dist),
            "--split-platforms",
        ],
        check=True,
    )
    zips = sorted(dist.glob(f"{m['id']}-{m['version']}-*.zip"))
    if len(zips) != len(m["platforms"]):
        raise SystemExit(f"expected {len(m['platforms'])} zips, got {[z.name for z in zips]}")
    for z in zips:
        validate(z)
    return zips


if __name__ == "__main__":
    import argparse

    argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    ).parse_args()  # --help prints how and exits; no other options
    for z in build():
        print(z)
