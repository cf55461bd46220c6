"""The built zip in a real Blender binary (Debian 13's 4.3.2 on Python 3.13): install, the
bundled cp313 PyWavelets, and the real ``blender --background --command mocap_clean``."""

from __future__ import annotations

import json

import numpy as np

from mocap_clean.take.bvh import read_bvh

from .conftest import ROOT

TAKE = ROOT / "sample_bvh" / "131_01.bvh"


def test_install_loads_the_bundled_cp313_pywavelets(debian, installed):
    assert 'Installed "mocap_clean"' in installed.stdout, installed.stdout
    probe = (
        "import sys, addon_utils, pywt, numpy; "
        "mod = sys.modules.get('bl_ext.user_default.mocap_clean'); "
        "print('PROBE', sys.version_info[:2], pywt._extensions._pywt.__file__, "
        "numpy.__version__, mod is not None, hasattr(__import__('bpy').types.Scene, "
        "'mocap_clean'))"
    )
    res = debian.run("blender", "--background", "--python-expr", probe)
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("PROBE")), None)
    assert line, res.stdout + res.stderr
    assert "(3, 13)" in line
    # Debian has no python3-pywavelets installed: the wheel from the zip is what loaded
    assert "extensions/.local" in line and "cpython-313" in line, line
    assert line.endswith("True True"), line


def test_batch_command_cleans_and_reports(debian, installed):
    take = debian.put(TAKE, f"{debian.work}/in/131_01.bvh")
    out = f"{debian.work}/out"
    report = f"{debian.work}/report.json"
    res = debian.run(
        "blender", "--background", "--command", "mocap_clean", take, "--out", out,
        "--report", report,
    )  # fmt: skip
    assert res.returncode == 0, res.stdout + res.stderr
    cleaned = debian.host(out + "/131_01.bvh")
    assert cleaned.is_file()
    entry = json.loads(debian.host(report).read_text())["takes"][0]
    assert entry["status"] == "ok" and entry["bones"] == ["Hips"], entry
    assert entry["frames"] == 994 and entry["output"].endswith("out/131_01.bvh")
    # only the hip position columns changed
    raw, new = read_bvh(str(TAKE)), read_bvh(str(cleaned))
    hip = raw.position_columns(0)
    others = np.ones(raw.data.shape[1], bool)
    others[hip] = False
    assert np.array_equal(raw.data[:, others], new.data[:, others])
    assert 0 < np.abs(raw.data[:, hip] - new.data[:, hip]).max()


def test_batch_command_exit_codes(debian, installed):
    good = debian.put(TAKE, f"{debian.work}/mixed/131_01.bvh")
    bad = debian.host(f"{debian.work}/mixed/broken.bvh")
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    res = debian.run(
        "blender", "--background", "--command", "mocap_clean", good.rsplit("/", 1)[0],
        "--out", f"{debian.work}/mixed_out",
    )  # fmt: skip
    assert res.returncode == 1, res.stdout + res.stderr
    assert "broken.bvh" in res.stdout + res.stderr
    assert debian.host(f"{debian.work}/mixed_out/131_01.bvh").is_file()
    usage = debian.run("blender", "--background", "--command", "mocap_clean", "--no-such-flag")
    assert usage.returncode == 2, usage.stdout + usage.stderr
    assert "usage:" in usage.stdout + usage.stderr
