"""Issue 25 classes 10, 11, 13: publishing is all-or-nothing at every instruction, files get the umask's
mode, a signal's exit code is 128 + the signal everywhere, and ``--out LINK`` follows the link."""

import json
import os
import pathlib
import signal
import stat
import subprocess
import sys
import time

import pytest
from auvdepth import files
from auvdepth.errors import InputError
from auvdepth.files import atomic_write_json, atomic_write_text, publish_folder, staged_outputs
from auvdepth.scripts.studies.robustness import safe_flight, turns

OLD = {"a.txt": "old a", "b.txt": "old b"}
NEW = {"a.txt": "new a", "b.txt": "new b", "c.txt": "new c"}


def _write_set(folder, content):
    for name, text in content.items():
        (folder / name).write_text(text)


def _set_in(folder):
    return {p.name: p.read_text() for p in folder.iterdir()} if folder.is_dir() else None


class _Stop(BaseException):
    pass


def _interrupting(monkeypatch, after):
    """Make the n-th file-system rename-like call (os.rename, os.replace, files._exchange) raise."""
    calls = {"n": 0}

    def wrap(real):
        def call(*a, **k):
            calls["n"] += 1
            if calls["n"] == after:
                raise _Stop
            return real(*a, **k)
        return call
    for name in ("rename", "replace"):
        monkeypatch.setattr(os, name, wrap(getattr(os, name)))
    monkeypatch.setattr(files, "_exchange", wrap(files._exchange))


@pytest.mark.parametrize("after", [1, 2, 3])
@pytest.mark.parametrize("fallback", [False, True])
def test_publish_folder_is_all_or_nothing_at_every_step(tmp_path, monkeypatch, after, fallback):
    out = tmp_path / "set"
    out.mkdir()
    _write_set(out, OLD)
    if fallback:
        monkeypatch.setattr(files, "_exchange", lambda a, b: (_ for _ in ()).throw(OSError(38, "ENOSYS")))
    _interrupting(monkeypatch, after)
    try:                                               # fewer calls than `after`: it completes
        with publish_folder(out) as tmp:
            _write_set(tmp, NEW)
    except _Stop:
        pass
    assert _set_in(out) in (OLD, NEW), _set_in(out)
    monkeypatch.undo()
    with publish_folder(out) as tmp:                   # and the next publish works, leaving nothing beside
        _write_set(tmp, NEW)
    assert _set_in(out) == NEW
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]


@pytest.mark.parametrize("after", [1, 2, 3])
def test_staged_outputs_never_mix_old_and_new(tmp_path, monkeypatch, after):
    out = tmp_path / "o"
    out.mkdir()
    _write_set(out, {"x.c": "old c", "x.h": "old h"})
    (out / "keep.txt").write_text("other")
    _interrupting(monkeypatch, after)
    try:
        with staged_outputs(out) as stage:
            _write_set(stage, {"x.c": "new c", "x.h": "new h"})
    except _Stop:
        pass
    pair = (_set_in(out)["x.c"], _set_in(out)["x.h"])
    assert pair in (("old c", "old h"), ("new c", "new h")), pair
    assert _set_in(out)["keep.txt"] == "other"


def test_outputs_get_the_umask_mode(tmp_path):
    old = os.umask(0o022)
    try:
        path = tmp_path / "f.txt"
        path.write_text("x")
        os.chmod(path, 0o644)
        atomic_write_text(path, "y")                          # a rerun keeps 0644, not mkstemp's 0600
        assert stat.S_IMODE(path.stat().st_mode) == 0o644
        atomic_write_text(tmp_path / "g.txt", "y")
        assert stat.S_IMODE((tmp_path / "g.txt").stat().st_mode) == 0o644
        os.umask(0o077)
        atomic_write_text(tmp_path / "h.txt", "y")
        assert stat.S_IMODE((tmp_path / "h.txt").stat().st_mode) == 0o600
    finally:
        os.umask(old)


def test_out_link_is_followed(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    _write_set(real, OLD)
    link = tmp_path / "link"
    link.symlink_to(real)
    with publish_folder(link) as tmp:
        _write_set(tmp, NEW)
    assert link.is_symlink() and os.readlink(link) == str(real)       # the link stays a link
    assert _set_in(real) == NEW


def test_non_writable_out_is_refused_before_the_work(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes everywhere")
    out = tmp_path / "ro"
    out.mkdir()
    os.chmod(out, 0o500)
    try:
        with pytest.raises(InputError, match="not writable"), publish_folder(out):
            raise AssertionError("the body must not run")
    finally:
        os.chmod(out, 0o700)


def test_out_where_no_folder_can_be_made_names_out_not_the_staging_folder():
    """/proc takes no new folder (even for root): the one line names --out and the fix, never the
    hidden .x.tmp-* folder the set is staged in, and the work never starts."""
    if not os.path.isdir("/proc/self"):
        pytest.skip("no /proc on this system")
    with pytest.raises(InputError) as err, publish_folder("/proc/x"):
        raise AssertionError("the body must not run")
    message = str(err.value)
    assert message.startswith("--out /proc/x: ") and "choose another --out" in message, message
    assert ".tmp-" not in message and "\n" not in message, message


def test_figures_out_where_no_folder_can_be_made_is_one_line_naming_out():
    if not os.path.isdir("/proc/self"):
        pytest.skip("no /proc on this system")
    r = subprocess.run([sys.executable, "-m", "auvdepth", "figures", "--quick", "--out", "/proc/x"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == "", (r.returncode, r.stdout)
    assert r.stderr.count("\n") == 1 and "--out /proc/x" in r.stderr and ".tmp-" not in r.stderr, r.stderr


@pytest.mark.parametrize("returned", [130, 0, 2])
def test_exit_code_is_128_plus_the_signal_received(monkeypatch, returned):
    from auvdepth.scripts import cli

    def run(args):                                  # a command that handles the interrupt itself
        if returned == 2:
            return 2
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
        except KeyboardInterrupt:
            return returned
        return 99

    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda *a: parser)
    args = parser.parse_args(["params"])
    monkeypatch.setattr(parser, "parse_args", lambda argv=None: args)
    monkeypatch.setattr(args, "run", run)
    assert cli.main(["params"]) == (143 if returned != 2 else 2)


def test_the_json_writer_gives_the_bytes_the_committed_records_have(tmp_path):
    """atomic_write_json writes what the studies wrote by hand (indent, default, a final newline): rewriting the
    committed bound record and waves study through it gives their bytes."""
    root = pathlib.Path(__file__).resolve().parents[2]
    for committed, indent, extra in ((root / "scripts" / "studies" / "optimal" / "bound_record.json", 1, {"default": float}),
                                     (root / "docs" / "data" / "waves.json", 1, {}),
                                     (root / "docs" / "figures" / "results.json", 2, {"default": float})):
        out = tmp_path / committed.name
        atomic_write_json(out, json.loads(committed.read_text()), indent=indent, **extra)
        assert out.read_bytes() == committed.read_bytes(), committed.name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bound_record.json", "results.json", "waves.json"]


@pytest.mark.parametrize(("study", "path_name", "writer"), [(turns, "TURNS_JSON", "write_json"),
                                                            (safe_flight, "STRAIGHT_JSON", "write_straight_json"),
                                                            (safe_flight, "OVERSHOOTS_JSON", "write_overshoots_json")])
def test_the_studies_json_writers_give_the_committed_bytes(tmp_path, monkeypatch, study, path_name, writer):
    """The straight-flight, overshoot and turn studies write through atomic_write_json (they typed json.dumps
    and atomic_write_text again): their committed files, rewritten by their own writers, keep their bytes."""
    committed = getattr(study, path_name)
    monkeypatch.setattr(study, path_name, tmp_path / committed.name)
    getattr(study, writer)(json.loads(committed.read_text()))
    assert (tmp_path / committed.name).read_bytes() == committed.read_bytes()
