"""Run inside a Python that has bpy but NOT PyWavelets: install the built zip like a user,
clean a real take, run the batch command, disable/re-enable, uninstall.

    python tests/package/install_check.py ZIP TAKE.bvh OUTDIR

Prints one JSON line of findings for tests/package/test_extension_build.py to assert on.
BLENDER_USER_RESOURCES must point to an empty folder.
"""

from __future__ import annotations

import importlib.util
import json
import sys

zip_path, take, out_dir = sys.argv[1:4]
found = {"pywt_before": importlib.util.find_spec("pywt") is not None}

import bpy  # noqa: E402, I001  (bpy first: it makes addon_utils importable)
import addon_utils  # noqa: E402

MOD = "bl_ext.user_default.mocap_clean"
found["install"] = sorted(
    bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True
    )
)
import pywt  # noqa: E402

found["pywt_file"] = pywt.__file__
found["pywt_binary"] = pywt._extensions._pywt.__file__
bpy.ops.import_anim.bvh(filepath=take, update_scene_fps=True)
obj = bpy.context.active_object
found["clean"] = sorted(bpy.ops.mocap_clean.clean())
found["raw_action"] = obj.mocap_clean.raw_action.name if obj.mocap_clean.raw_action else None
found["report_bone"] = obj.mocap_clean.reports[0].bone
cli = sys.modules[MOD + ".cli"]
found["cli_code"] = cli.blender_command([take, "--out", out_dir, "--jobs", "1", "--quiet"])
addon_utils.disable(MOD, default_set=True)
found["after_disable"] = hasattr(bpy.types.Scene, "mocap_clean")
addon_utils.enable(MOD, default_set=True)
found["after_enable"] = hasattr(bpy.types.Scene, "mocap_clean")
repo_index = next(
    i for i, r in enumerate(bpy.context.preferences.extensions.repos) if r.module == "user_default"
)
found["uninstall"] = sorted(
    bpy.ops.extensions.package_uninstall(repo_index=repo_index, pkg_id="mocap_clean")
)
found["after_uninstall"] = hasattr(bpy.types.Scene, "mocap_clean") or MOD in (
    addon_utils.addons_fake_modules | {m: None for m in bpy.context.preferences.addons.keys()}
)
print("FOUND " + json.dumps(found))
