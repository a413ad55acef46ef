"""files.py (issue 14): a write that fails halfway leaves no file under its final name; sets publish together."""

import errno
import os

import numpy as np
import pytest
from auvdepth.errors import InputError, OutputError
from auvdepth.files import atomic_savetxt, atomic_writer, output_folder, read_capped, staged_outputs


class _FailingHalfway:
    """A fake file system write: the first half goes through, then ENOSPC (a full disk)."""

    def __init__(self, real, limit):
        self.real, self.limit, self.written = real, limit, 0

    def write(self, data):
        if self.written + len(data) > self.limit:
            self.real.write(data[: self.limit - self.written])
            raise OSError(errno.ENOSPC, "No space left on device")
        self.written += len(data)
        return self.real.write(data)

    def __getattr__(self, name):
        return getattr(self.real, name)


def test_a_write_failing_halfway_leaves_no_file(tmp_path):
    path = tmp_path / "run.csv"
    data = np.arange(3000.0).reshape(-1, 3)
    with pytest.raises(OutputError) as err, atomic_writer(path) as handle:
        np.savetxt(_FailingHalfway(handle, 5000), data, delimiter=",", fmt="%.10g")
    assert "No space left" in str(err.value) and str(path) in str(err.value)
    assert list(tmp_path.iterdir()) == []                     # nothing under the final name, no temporary


def test_a_failing_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "run.csv"
    atomic_savetxt(path, np.ones((2, 2)), header="a,b")
    old = path.read_bytes()
    with pytest.raises(OutputError), atomic_writer(path) as handle:
        handle.write("partial")
        raise OSError(errno.EFBIG, "File too large")
    assert path.read_bytes() == old and sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]


def test_a_folder_in_the_way_is_one_output_error(tmp_path):
    (tmp_path / "run.csv").mkdir()
    with pytest.raises(OutputError, match="folder of that name"):
        atomic_savetxt(tmp_path / "run.csv", np.ones((2, 2)), header="a,b")


def test_a_set_is_published_whole_or_not_at_all(tmp_path):
    out = tmp_path / "figs"
    with pytest.raises(OutputError), staged_outputs(out) as stage:
        (stage / "a.png").write_text("a")
        with atomic_writer(stage / "b.png") as handle:
            handle.write("b")
            raise OSError(errno.ENOSPC, "No space left on device")
    assert not out.exists() and list(tmp_path.iterdir()) == []
    with staged_outputs(out) as stage:
        (stage / "a.png").write_text("a")
        (stage / "b.png").write_text("b")
    assert sorted(p.name for p in out.iterdir()) == ["a.png", "b.png"]
    (out / "keep.txt").write_text("mine")
    with staged_outputs(out) as stage:                         # a folder with other files: they stay
        (stage / "a.png").write_text("A")
    assert (out / "a.png").read_text() == "A" and (out / "keep.txt").read_text() == "mine"
    assert [p.name for p in tmp_path.iterdir()] == ["figs"]


def test_empty_out_and_capped_reads(tmp_path):
    with pytest.raises(InputError, match="--out is empty"):
        output_folder("")
    big = tmp_path / "big"
    big.write_bytes(b"x" * 101)
    with pytest.raises(ValueError):
        read_capped(big, limit=100)
    assert read_capped(big, limit=101) == "x" * 101
    assert os.path.getsize(big) == 101
