"""What a probe found on the batch's Blender path: an armature only in a scene other than
the file's (left out with no word, or "no armature in the file"), an FBX with two takes (the
second written through as it was, with no word)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from tests.scratch import user_resources

os.environ["BLENDER_USER_RESOURCES"] = user_resources()

import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")


SAMPLES = Path(__file__).resolve().parents[2] / "sample_bvh"
TAKE = SAMPLES / "131_01.bvh"


def _armature(name: str):
    bpy.ops.import_anim.bvh(filepath=str(TAKE), update_scene_fps=True)
    obj = bpy.context.active_object
    obj.name = name
    return obj


def _move_to_new_scene(obj, scene_name: str) -> None:
    """``obj`` taken out of the file's scene into a new scene of its own."""
    other = bpy.data.scenes.new(scene_name)
    other.collection.objects.link(obj)
    for coll in list(obj.users_collection):
        if coll is not other.collection:
            coll.objects.unlink(obj)


def _run(registered, src: Path, tmp_path: Path, capsys, fmt: str = "blend"):
    report = tmp_path / "r.json"
    code = registered([str(src), "--out", str(tmp_path / "out"), "--format", fmt,
                       "--jobs", "1", "--report", str(report)])  # fmt: skip
    err = capsys.readouterr().err
    return code, err, json.loads(report.read_text())["takes"][0]


def test_an_armature_only_in_another_scene_is_named_in_a_warning(registered, tmp_path, capsys):
    src = tmp_path / "two_scenes.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.context.scene.name == "Scene"
    _armature("RigA")
    _move_to_new_scene(_armature("RigB"), "Scene2")
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    code, err, take = _run(registered, src, tmp_path, capsys)
    assert code == 0, err
    warning = (
        "armature RigB is only in scene 'Scene2', not the file's scene 'Scene': not cleaned "
        "(make it the active scene to clean it)"
    )
    assert warning in err, err
    assert warning in take["warnings"], take["warnings"]
    assert not any("RigA" in w for w in take["warnings"]), take["warnings"]


def test_the_only_armature_in_another_scene_is_not_no_armature(registered, tmp_path, capsys):
    src = tmp_path / "other_scene.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    _move_to_new_scene(_armature("Rig"), "Other")
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    code, err, take = _run(registered, src, tmp_path, capsys)
    assert code != 0
    assert "no armature in the file" not in take["error"], take["error"]
    assert "Rig in scene 'Other'" in take["error"], take["error"]
    assert "make 'Other' the active scene, and save" in take["error"], take["error"]
    assert "open the file in Blender" in take["error"], take["error"]


def _two_take_fbx(path: Path) -> None:
    """131_01 with its action and a copy of it, written as an FBX of two takes (takeA,
    takeB: Blender's exporter writes every action of the armature as a take)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj = _armature("131_01")
    action = obj.animation_data.action
    action.name = "takeA"
    action.copy().name = "takeB"
    bpy.ops.export_scene.fbx(filepath=str(path), object_types={"ARMATURE"},
                             bake_anim_use_all_actions=True, bake_anim_use_nla_strips=False,
                             add_leaf_bones=False)  # fmt: skip


@pytest.mark.parametrize(
    ("fmt", "fate"),
    [("fbx", "written as it was"), ("blend", "written as it was"),
     ("bvh", "not written (a BVH file holds one take)")],
)  # fmt: skip
def test_the_takes_of_an_fbx_not_cleaned_are_named(registered, tmp_path, capsys, fmt, fate):
    src = tmp_path / "two_takes.fbx"
    _two_take_fbx(src)
    code, err, take = _run(registered, src, tmp_path, capsys, fmt)
    assert code == 0, err
    warning = (
        f"the file holds 2 takes for armature 131_01: only 'takeA' was cleaned; 'takeB' is {fate}"
    )
    assert warning in err, err
    assert warning in take["warnings"], take["warnings"]


def test_a_one_take_fbx_has_no_takes_warning(registered, tmp_path, capsys):
    src = tmp_path / "one_take.fbx"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    _armature("131_01")
    bpy.ops.export_scene.fbx(filepath=str(src), object_types={"ARMATURE"},
                             add_leaf_bones=False)  # fmt: skip
    code, err, take = _run(registered, src, tmp_path, capsys, "fbx")
    assert code == 0, err
    assert not any("takes for armature" in w for w in take["warnings"]), take["warnings"]
