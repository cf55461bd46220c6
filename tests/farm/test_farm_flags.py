"""The cleaning flags a farm task gets are the command line's, parsed again to the same
settings; OpenJD range expressions."""

from __future__ import annotations

import shlex

import pytest

from mocap_clean.batch.args import build_parser
from mocap_clean.batch.farm import cleaning_flags, parse_cleaning_flags, settings
from mocap_clean.batch.openjd import parse_range


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["--preset", "paper2016", "--noise-m", "0.002", "--no-holds-are-dropouts"],
        ["--bones", "all", "--lock-feet", "--rotation-pop-min-deg", "12.5", "--overwrite"],
        ["--reduce-keys", "--key-location-mm", "0.25", "--unit", "cm", "--noise-m", "auto"],
        ["--velocity-limit-m-s", "0.1", "--wavelet", "db4", "--use-wavelet-acceleration"],
        ["--frames", "101-400", "--blend", "0.25", "--smoothing", "2"],  # issue 17 §8, §9
    ],
)
def test_cleaning_flags_parse_back_to_the_same_settings(argv):
    parser = build_parser()
    cmd = ["t.bvh", "--out", "o", "--recursive", "--format", "blend", "--jobs", "3", *argv]
    args = parser.parse_args([*cmd, "--report", "r.json", "--job-bundle", "b"])
    flags = cleaning_flags(parser, args)
    assert not {"--out", "--recursive", "--format", "--jobs", "--report", "--job-bundle"} & set(
        flags
    )
    _, again = parse_cleaning_flags(shlex.join(flags), "o")
    assert settings(again) == settings(args)
    for name in ("bones", "unit", "overwrite", "lock_feet", "preset", "frames", "blend"):
        assert getattr(again, name) == getattr(args, name)


def test_range_expressions():
    assert parse_range("7") == [7]
    assert parse_range("0-24") == list(range(25))
    assert parse_range("1,3,7-11:2") == [1, 3, 7, 9, 11]
