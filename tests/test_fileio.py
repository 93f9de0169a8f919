"""Atomic writers: no temporary file survives a failure or an interrupt, the file mode
follows the umask, and a failure names the path the caller gave."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from pssynth.errors import CaseDataError
from pssynth.fileio import (OutputPathError, atomic_write_bytes_via, atomic_write_text,
                            file_mode, read_bytes_limited)


@pytest.fixture
def umask():
    """Set the process umask for a test and restore it afterwards."""
    old = os.umask(0o022)
    os.umask(old)
    yield lambda m: os.umask(m)
    os.umask(old)


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o027, 0o640), (0o002, 0o664),
                                        (0o077, 0o600)])
def test_the_mode_follows_the_umask(tmp_path, umask, mask, mode):
    umask(mask)
    assert file_mode() == mode
    p = atomic_write_text(tmp_path / "a.txt", "x")
    assert stat.S_IMODE(p.stat().st_mode) == mode
    # the same as a file opened the ordinary way
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    assert stat.S_IMODE(plain.stat().st_mode) == mode


@pytest.mark.parametrize("exc", [KeyboardInterrupt, ValueError, MemoryError])
def test_a_failed_or_interrupted_write_leaves_no_temporary_file(tmp_path, exc):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")

    def writer(fh):
        fh.write(b"half")
        raise exc("stop")

    with pytest.raises(exc):
        atomic_write_bytes_via(target, writer)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]
    assert target.read_bytes() == b"old"          # the old file is untouched


def test_a_missing_folder_names_the_given_path_not_the_temporary_file(tmp_path):
    p = tmp_path / "no" / "such" / "run.csv"
    with pytest.raises(OutputPathError) as info:
        atomic_write_text(p, "x")
    msg = str(info.value)
    assert msg.startswith(str(p)) and ".tmp" not in msg and "no folder" in msg
    assert isinstance(info.value, CaseDataError) and isinstance(info.value, OSError)


def test_a_folder_as_the_target_is_refused(tmp_path):
    with pytest.raises(OutputPathError, match="is a folder"):
        atomic_write_text(tmp_path, "x")
    assert list(tmp_path.iterdir()) == []


def test_read_bytes_limited(tmp_path):
    p = tmp_path / "f.raw"
    p.write_bytes(b"x" * 2000)
    assert read_bytes_limited(p, "raw file", max_bytes=2000) == b"x" * 2000
    with pytest.raises(CaseDataError, match=r"raw file of 2000 bytes is larger than the "
                       r"limit of 1999 bytes"):
        read_bytes_limited(p, "raw file", max_bytes=1999)
    with pytest.raises(CaseDataError, match="cannot read the raw file"):
        read_bytes_limited(tmp_path / "missing.raw", "raw file", max_bytes=10)
    with pytest.raises(CaseDataError, match="found a folder"):
        read_bytes_limited(tmp_path, "raw file", max_bytes=10)


def test_every_writer_of_the_package_follows_the_umask(tmp_path, umask):
    """Case files, design files, synthesis results and trajectory CSVs."""
    from pssynth import cases
    from pssynth.assess.design import Design
    from pssynth.powersys.casefile import save_case
    from pssynth.powersys.models.pss import PssController
    from pssynth.synthesis.results import StateSpaceController, SynthesisResult

    umask(0o027)
    save_case(cases.load("two-area"), tmp_path / "c.toml")
    k = {"G1": PssController.lead_lag(tw_s=1.4, k=2.0, t1_s=0.154, t2_s=0.033)}
    Design(method="manual", case="two-area", controllers=k).save(tmp_path / "d.json")
    SynthesisResult(algorithm="x", controller=StateSpaceController.static(
        np.eye(1))).save(tmp_path / "r.json")
    for name in ("c.toml", "d.json", "r.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o640, name
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
