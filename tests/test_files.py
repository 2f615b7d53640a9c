import os
import re
import stat
import subprocess
import sys

import pytest

from lmslam.errors import ConfigError, DataFormatError
from lmslam.files import (
    LOCK_FILE,
    atomic_write_bytes,
    atomic_write_text,
    hold_folder,
    read_json,
    read_text,
    release_folder,
    torn_tail,
)


def test_atomic_write_replaces_and_leaves_no_temporary_file(tmp_path):
    path = tmp_path / "sub" / "file.txt"
    atomic_write_text(path, "one")
    atomic_write_text(path, "two")
    assert path.read_text() == "two"
    assert [p.name for p in path.parent.iterdir()] == ["file.txt"]


def test_a_failed_write_leaves_the_old_file_and_no_temporary_one(tmp_path):
    path = tmp_path / "file.txt"
    atomic_write_text(path, "old")
    with pytest.raises(TypeError):
        atomic_write_bytes(path, None)  # type: ignore[arg-type]  # fails inside the write
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["file.txt"]


def test_a_write_that_cannot_be_done_names_the_path_given_not_the_temporary_file(tmp_path):
    folder = tmp_path / "a-folder"
    folder.mkdir()
    with pytest.raises(IsADirectoryError) as info:
        atomic_write_text(folder, "x")
    assert info.value.filename == str(folder) and ".tmp" not in str(info.value)
    assert [p.name for p in tmp_path.iterdir()] == ["a-folder"] and not list(folder.iterdir())
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    with pytest.raises(FileExistsError, match=re.escape(str(blocked))):
        atomic_write_text(blocked / "x.json", "x")  # its folder is a file: that is named


def test_atomic_write_gives_the_permissions_a_plain_write_would(tmp_path):
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    written = atomic_write_text(tmp_path / "atomic.txt", "x")
    assert stat.S_IMODE(written.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)  # not 0600


HOLDER = ("import sys, time\nfrom lmslam.files import hold_folder\nhold_folder(sys.argv[1])\n"
          "print('held', flush=True)\ntime.sleep(60)\n")


def test_a_folder_another_run_holds_is_refused_until_that_run_ends(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
        folder = re.escape(str(tmp_path.resolve()))
        holder = rf"option '--out': {folder} is being written by another lmslam run"
        with pytest.raises(ConfigError, match=rf"{holder} \(pid {proc.pid}\); wait for it to end"):
            hold_folder(tmp_path)
    finally:
        proc.kill()  # killed outright: the operating system lets go of its lock
        proc.wait()
    hold_folder(tmp_path)
    hold_folder(tmp_path)  # this process may hold it again (a driver and its learning run)
    release_folder(tmp_path)
    assert (tmp_path / LOCK_FILE).read_text() == f"pid {os.getpid()}\n"
    release_folder(tmp_path)
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:  # released: another process takes it
        assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    finally:
        proc.kill()
        proc.wait()


def test_text_and_json_that_do_not_read_name_the_file_and_line(tmp_path):
    path = tmp_path / "state.json"
    path.write_bytes(b'{"a":\n 1}')
    assert read_json(path) == {"a": 1} and read_text(path) == '{"a":\n 1}'
    path.write_bytes(b'{"a":\n \xff}')
    with pytest.raises(DataFormatError, match=r"state.json:2: damaged record, not UTF-8 text; delete it$"):
        read_json(path, "record", "delete it")
    path.write_bytes(b'{"a":\n')
    with pytest.raises(DataFormatError, match=r"state.json:2: damaged file, not valid JSON: Expecting val"):
        read_json(path)
    assert [torn_tail(b) for b in (b"", b"a\n", b"a\nb", b"ab")] == [0, 2, 2, 0]


def test_a_folder_held_twice_stays_locked_until_the_last_release(tmp_path):
    fcntl = pytest.importorskip("fcntl")  # no advisory locks on Windows

    def locked() -> bool:  # another open file description, as another process would have
        with open(tmp_path / LOCK_FILE, encoding="utf-8") as fh:
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
            return False

    hold_folder(tmp_path)
    hold_folder(tmp_path)
    release_folder(tmp_path)
    assert locked()
    release_folder(tmp_path)
    assert not locked()
