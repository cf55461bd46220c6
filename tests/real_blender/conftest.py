"""A real Blender binary: Debian 13's Blender 4.3.2 (Python 3.13) in a chroot.

The chroot is made once by ``make debian-blender`` (tools/debian_blender.sh) and cached
outside the work tree. These tests build the Linux zip, install it with Blender's own command
line into a fresh home folder inside the chroot, and run the batch command and a UI session
there. Without the chroot they are skipped, except on CI, where that is a failure.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import uuid
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "tools" / "debian_blender.sh"
sys.path.insert(0, str(ROOT / "tools"))


def chroot_root() -> Path:
    out = subprocess.run(["bash", str(SCRIPT), "path"], capture_output=True, text=True)
    return Path(out.stdout.strip())


@dataclass
class Debian:
    """A per-session work folder inside the chroot; paths are given as the chroot sees them."""

    root: Path  # the chroot on the host
    work: str  # e.g. /tmp/mocap_clean_test_<id>, inside the chroot

    def host(self, inside: str) -> Path:
        """Host path of a path inside the chroot."""
        return self.root / inside.lstrip("/")

    def put(self, src: Path, inside: str) -> str:
        dst = self.host(inside)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
        return inside

    def run(self, *cmd: str, timeout: float = 300) -> subprocess.CompletedProcess:
        """Run ``cmd`` in the chroot with HOME = the session's own (fresh) home folder."""
        return subprocess.run(
            ["bash", str(SCRIPT), "run", "env", f"HOME={self.work}/home", *cmd],
            capture_output=True,
            text=True,
            timeout=timeout,
        )


@pytest.fixture(scope="session")
def debian():
    if os.geteuid() != 0 or not (chroot_root() / ".mocap_clean_ready").is_file():
        if os.environ.get("CI"):
            pytest.fail("the Debian Blender chroot is missing: `make debian-blender` makes it")
        pytest.skip("no Debian Blender chroot: `make debian-blender` makes it (as root)")
    work = f"/tmp/mocap_clean_test_{uuid.uuid4().hex[:8]}"
    deb = Debian(chroot_root(), work)
    deb.host(work + "/home").mkdir(parents=True)
    yield deb
    shutil.rmtree(deb.host(work), ignore_errors=True)


@pytest.fixture(scope="session")
def installed(debian, tmp_path_factory):
    """The built Linux zip installed and enabled with ``blender --command extension``."""
    import build_extension

    zips = build_extension.build(tmp_path_factory.mktemp("dist"))
    linux = next(z for z in zips if z.name.endswith("linux_x64.zip"))
    inside = debian.put(linux, f"{debian.work}/{linux.name}")
    res = debian.run(
        "blender", "--command", "extension", "install-file", "--repo", "user_default",
        "--enable", inside,
    )  # fmt: skip
    assert res.returncode == 0, res.stdout + res.stderr
    return res
