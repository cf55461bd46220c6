"""Every benchmark runs end to end in its quick mode (bench/smoke.py, ``make bench-smoke``:
tiny takes, one seed, one repeat, warnings as errors), so a change that breaks one fails
``make test``; and ``make bench`` runs every benchmark there is.

bench/blender_speed.py needs bpy: these tests run on the main virtualenv (bpy 5.0.1) only, as
the Makefile runs just tests/blender, tests/cli and tests/package on the others.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("bench_smoke", ROOT / "bench" / "smoke.py")
smoke = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(smoke)


@pytest.mark.parametrize("script", smoke.scripts(), ids=lambda p: p.stem)
def test_benchmark_runs_in_quick_mode(script, tmp_path):
    code, text, _ = smoke.run(script, tmp_path)
    assert code == 0, f"{script.name} failed in quick mode:\n{text[-6000:]}"
    assert any(p.suffix == ".md" for p in tmp_path.iterdir()), f"{script.name} wrote no table"


def test_make_bench_runs_every_benchmark():
    recipe = re.search(r"^bench: .*\n((?:\t.*\n)+)", (ROOT / "Makefile").read_text(), re.M)
    assert recipe, "no bench target in the Makefile"
    listed = re.findall(r"bench/(\w+\.py)", recipe.group(1))
    assert sorted(listed) == [p.name for p in smoke.scripts()]


def test_warning_filters_follow_the_tests():
    options = smoke.warning_options()
    assert options[0] == "error"
    assert "ignore:unclosed file:ResourceWarning" in options
    assert not any("Pytest" in o for o in options)  # pytest's own categories are left out
