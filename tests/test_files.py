"""files.publish_folder: a set of outputs replaces a folder whole, or not at all (issue 13)."""

import threading

import pytest
from auvdepth.errors import InputError
from auvdepth.files import publish_folder


def _write_set(path, names, content):
    with publish_folder(path, owned=lambda n: n.endswith(".txt")) as tmp:
        for n in names:
            (tmp / n).write_text(content)


def test_a_new_set_replaces_the_old_one_whole(tmp_path):
    out = tmp_path / "set"
    _write_set(out, ["a.txt", "b.txt"], "old")
    _write_set(out, ["a.txt", "c.txt"], "new")
    assert {p.name: p.read_text() for p in out.iterdir()} == {"a.txt": "new", "c.txt": "new"}
    assert [p.name for p in tmp_path.iterdir()] == ["set"]                 # nothing left beside it


def test_a_failing_run_leaves_the_old_set(tmp_path):
    out = tmp_path / "set"
    _write_set(out, ["a.txt"], "old")
    with pytest.raises(RuntimeError), publish_folder(out, owned=lambda n: n.endswith(".txt")) as tmp:
        (tmp / "a.txt").write_text("half")
        raise RuntimeError("interrupted")
    assert {p.name: p.read_text() for p in out.iterdir()} == {"a.txt": "old"}
    assert [p.name for p in tmp_path.iterdir()] == ["set"]


def test_a_folder_with_other_files_is_refused_and_kept(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.md").write_text("keep")
    with pytest.raises(InputError, match="not part of a previous output set"):
        _write_set(out, ["a.txt"], "x")
    assert (out / "notes.md").read_text() == "keep"


def test_concurrent_publishers_leave_one_whole_set(tmp_path):
    out = tmp_path / "set"
    errors = []

    def publish(k):
        try:
            _write_set(out, [f"{k}.txt", "common.txt"], str(k))
        except Exception as err:
            errors.append(err)
    threads = [threading.Thread(target=publish, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    names = sorted(p.name for p in out.iterdir())
    assert len(names) == 2 and "common.txt" in names                     # one set, never a mix
    k = next(n for n in names if n != "common.txt").split(".")[0]
    assert (out / "common.txt").read_text() == k
