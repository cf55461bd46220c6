"""One description per parameter: validation, flags, panel and README all come from it."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import pytest

from mocap_clean.batch.args import build_parser, params_from_args
from mocap_clean.core import Params
from mocap_clean.core.params import PRESETS, display_unit, param_infos, parameter_table

README = Path(__file__).resolve().parents[2] / "docs" / "parameters.md"


def test_every_field_is_described_once():
    for f, info in param_infos():
        assert info.label and info.help and info.method in ("robust", "wavelet_kalman", "both")
        assert len(info.label) <= 14, f.name  # fits the sidebar (checked in pixels elsewhere)


def test_the_panel_shows_lengths_in_mm_and_the_rest_as_stored():
    shown = {f.name: display_unit(info) for f, info in param_infos()}
    assert shown["pop_min_offset_m"] == ("mm", 1000.0)
    assert shown["kalman_noise_m"] == ("mm", 1000.0)
    assert shown["bridge_max_s"] == ("s", 1.0)
    assert shown["velocity_limit_m_s"] == ("m/s", 1.0)
    assert shown["weak_tracking"] == ("", 1.0)
    assert "| m (panel: mm) |" in parameter_table()


def test_readme_table_is_the_generated_one():
    assert parameter_table() in README.read_text(), "run tools/readme_params.py"


@pytest.mark.parametrize(("f", "info"), [(f, i) for f, i in param_infos() if i.lo is not None])
def test_ranges_are_enforced_from_the_table(f, info):
    if isinstance(f.default, float) and info.hi != float("inf"):
        with pytest.raises(ValueError, match=f.name):
            Params(**{f.name: info.hi * 1.5 + 1.0})
    with pytest.raises(ValueError, match=f.name):
        Params(**{f.name: info.lo - 1.0 if info.lo > 0 else -1.0})


def test_every_field_has_a_flag_and_presets_share_one_name():
    parser = build_parser()
    flags = {a.dest for a in parser._actions if isinstance(a, argparse.Action)}
    assert {f.name for f in dataclasses.fields(Params)} <= flags
    preset = next(a for a in parser._actions if a.dest == "preset")
    assert tuple(preset.choices) == tuple(PRESETS)
    for key, (_, _, params) in PRESETS.items():
        assert (
            params_from_args(parser.parse_args(["x.bvh", "--out", "o", "--preset", key])) == params
        )
    args = parser.parse_args(
        ["x.bvh", "--out", "o", "--noise-m", "auto", "--pop-min-offset-m", "0.007"]
    )
    assert params_from_args(args) == Params(pop_min_offset_m=0.007)
