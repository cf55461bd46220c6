"""The farm flags' usage errors: found before anything runs, exit 2, nothing written."""

from __future__ import annotations

import subprocess
import sys

import pytest

from .conftest import ROOT, SAMPLES, env, run_cli

TAKE = SAMPLES / "131_01.bvh"


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--job-bundle", "B", "--chunk-size", "0"], "--chunk-size must be at least 1"),
        (["--job-bundle", "B", "--chunk-size", "151"], "at most 150"),
        (["--chunk-size", "10"], "give --job-bundle DIR too"),
        (["--job-bundle", "B", "--dask", "tcp://127.0.0.1:1"], "give one of them"),
    ],
)
def test_bad_farm_flags(tmp_path, flags, message):
    flags = [str(tmp_path / "b") if f == "B" else f for f in flags]
    res = run_cli(TAKE, "--out", tmp_path / "out", *flags)
    assert res.returncode == 2 and message in res.stderr, res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_unusable_bundle_folders(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    res = run_cli(TAKE, "--out", tmp_path / "out", "--job-bundle", afile)
    assert res.returncode == 2 and "is a file, not a folder" in res.stderr
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    res = run_cli(TAKE, "--out", tmp_path / "out", "--job-bundle", busy)
    assert res.returncode == 2 and "is not empty" in res.stderr
    assert [p.name for p in busy.iterdir()] == ["notes.txt"]
    bundle = tmp_path / "bundle"
    assert run_cli(TAKE, "--out", tmp_path / "out", "--job-bundle", bundle).returncode == 0
    before = (bundle / "manifest.json").read_bytes()
    res = run_cli(SAMPLES / "131_03.bvh", "--out", tmp_path / "out", "--job-bundle", bundle)
    assert res.returncode == 2 and "use --overwrite to replace it" in res.stderr
    assert (bundle / "manifest.json").read_bytes() == before
    res = run_cli(
        SAMPLES / "131_03.bvh", "--out", tmp_path / "out", "--job-bundle", bundle, "--overwrite"
    )
    assert res.returncode == 0 and b"131_03.bvh" in (bundle / "manifest.json").read_bytes()
    assert not (tmp_path / "out").exists()  # bundles clean nothing


def test_a_batch_error_is_reported_before_the_bundle(tmp_path):
    # the local batch's own checks come first: two takes to one output
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    for d in ("a", "b"):
        (tmp_path / d / "t.bvh").write_bytes(TAKE.read_bytes())
    res = run_cli(
        tmp_path / "a" / "t.bvh",
        tmp_path / "b" / "t.bvh",
        "--out",
        tmp_path / "out",
        "--job-bundle",
        tmp_path / "bundle",
    )
    assert res.returncode == 2 and "would both be written to" in res.stderr
    assert not (tmp_path / "bundle").exists()


def test_dask_without_distributed_is_a_usage_error(tmp_path):
    code = (
        "import sys; sys.modules['distributed'] = None\n"  # as if it were not installed
        "from mocap_clean.cli import main\n"
        f"sys.exit(main([{str(TAKE)!r}, '--out', {str(tmp_path / 'out')!r}, "
        "'--dask', 'tcp://127.0.0.1:8786']))"
    )
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env()
    )
    assert res.returncode == 2 and "--dask needs the distributed package" in res.stderr
    assert "pip install" in res.stderr and not (tmp_path / "out").exists()


def test_a_dask_scheduler_file_that_is_none_is_said(tmp_path):
    # torture run of issue 18: a garbage scheduler file was a traceback (AssertionError), a
    # missing one "missing port number in address"
    pytest.importorskip("distributed", reason="make venv installs it")
    bad = tmp_path / "s.json"
    bad.write_text("{garbage")
    for address, message in ((bad, "not a Dask scheduler file"), ("nofile.json", "no such")):
        res = run_cli(TAKE, "--out", tmp_path / "out", "--dask", address)
        assert res.returncode == 2 and message in res.stderr, res.stderr
        assert "Traceback" not in res.stderr
        assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_a_bundle_that_cannot_be_written_is_said_and_left_out(tmp_path, monkeypatch, capsys):
    # torture run of issue 18: a full disk while writing the bundle was a traceback, and an
    # empty bundle folder was left
    import errno

    from mocap_clean import cli
    from mocap_clean.batch import openjd

    def full(path, text):
        raise OSError(errno.ENOSPC, "No space left on device", path)

    monkeypatch.setattr(openjd, "write_atomic", full)
    bundle = tmp_path / "jb"
    rc = cli.main([str(TAKE), "--out", str(tmp_path / "out"), "--job-bundle", str(bundle)])
    err = capsys.readouterr().err
    assert rc == 2 and "No space left on device" in err and "no bundle was written" in err
    assert "Traceback" not in err and not bundle.exists()
