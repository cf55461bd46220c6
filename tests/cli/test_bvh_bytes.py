"""The batch's BVH reader keeps no copy of the file's bytes (issue 18's memory budget): the
rows' text is read back from the file, a block at a time, when the output is written - the
same bytes as from a kept copy - and a file changed meanwhile writes nothing."""

from __future__ import annotations

import os

import numpy as np
import pytest

from mocap_clean.take import bvh as bvh_module
from mocap_clean.take.bvh import BVHError, read_bvh, write_bvh

from .test_cli import SAMPLES


@pytest.mark.parametrize("block", [64, 4 * 2**20])  # blocks shorter than a row; the default
def test_released_bytes_write_the_same_file(tmp_path, monkeypatch, block):
    monkeypatch.setattr(bvh_module, "_BLOCK_BYTES", block)
    src = tmp_path / "take.bvh"
    # CR LF and LF rows mixed, Latin-1 names, blank lines at the end: all kept as they were
    text = (SAMPLES / "131_01.bvh").read_bytes().replace(b"JOINT LeftHip", b"JOINT Hanch\xe9", 1)
    rows = text.split(b"\n")
    src.write_bytes(
        b"\n".join(r + b"\r" if k % 7 == 3 else r for k, r in enumerate(rows)) + b"\n\n"
    )
    kept, released = read_bvh(src), read_bvh(src, keep_bytes=False)
    assert released.rows.lines.raw is None  # no copy of the file held
    np.testing.assert_array_equal(kept.data, released.data)
    cols = kept.position_columns(0)
    for b, name in ((kept, "a.bvh"), (released, "b.bvh")):
        write_bvh(b, {c: b.data[:, c] + 0.5 for c in cols}, tmp_path / name)
    assert (tmp_path / "a.bvh").read_bytes() == (tmp_path / "b.bvh").read_bytes()
    write_bvh(released, {}, tmp_path / "same.bvh")
    assert (tmp_path / "same.bvh").read_bytes() == src.read_bytes()


def test_a_file_changed_before_it_is_written_writes_nothing(tmp_path):
    src = tmp_path / "take.bvh"
    src.write_bytes((SAMPLES / "131_01.bvh").read_bytes())
    b = read_bvh(src, keep_bytes=False)
    with open(src, "ab") as f:  # another program appends to it meanwhile
        f.write(b"0 " * 10 + b"\n")
    with pytest.raises(BVHError, match="changed while it was being cleaned"):
        write_bvh(b, {}, tmp_path / "out.bvh")
    st = src.stat()  # the same size, another time: changed too
    b = read_bvh(src, keep_bytes=False)
    os.utime(src, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    with pytest.raises(BVHError, match="changed while it was being cleaned"):
        write_bvh(b, {}, tmp_path / "out2.bvh")
