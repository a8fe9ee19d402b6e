"""Atomic outputs: signals, a full disk, stale temporary files, one writer per output."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import pytest

from lsqi_prep.atomic import atomic_path, atomic_text, output_lock
from lsqi_prep.errors import OutputError

ROOT = Path(__file__).resolve().parents[1]


def _leftovers(folder: Path, keep=("out.txt",)) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in keep)


def test_write_replaces_and_leaves_nothing_else(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with atomic_text(target) as f:
        f.write("new")
        assert target.read_text() == "old"  # not replaced before the block ends
        assert (tmp_path / ".out.txt.lock").exists()
    assert target.read_text() == "new"
    assert _leftovers(tmp_path) == []


def test_an_error_in_the_block_keeps_the_previous_file(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(ZeroDivisionError), atomic_text(target) as f:
        f.write("partial")
        1 / 0  # noqa: B018
    assert target.read_text() == "old"
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("where", ["write", "fsync"])
def test_simulated_full_disk_names_the_output(tmp_path, monkeypatch, where):
    target = tmp_path / "out.txt"
    target.write_text("old")

    def full(*args, **kw):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    if where == "fsync":  # delayed allocation (NFS, ext4) reports it only here
        monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OutputError, match=rf"^no space left on device writing {target}$"):
        with atomic_path(target) as tmp:
            with open(tmp, "w") as f:
                f.write("x" * 100)
            if where == "write":
                full()
    monkeypatch.undo()
    assert target.read_text() == "old"
    assert _leftovers(tmp_path) == []


def test_an_unwritable_folder_names_the_output(tmp_path, monkeypatch):
    folder = tmp_path / "ro"
    folder.mkdir()
    if os.geteuid() == 0:
        # root writes into any folder: refuse the way the kernel refuses everyone else.
        real = os.open

        def refuse(path, flags, *args, **kwargs):
            if str(path).startswith(str(folder)) and flags & os.O_CREAT:
                raise PermissionError(13, "Permission denied", str(path))
            return real(path, flags, *args, **kwargs)

        monkeypatch.setattr(os, "open", refuse)
    else:
        folder.chmod(0o500)
    try:
        with pytest.raises(OutputError, match=r"cannot write .*ro/out.txt: permission denied"):
            with atomic_text(folder / "out.txt") as f:
                f.write("x")
    finally:
        folder.chmod(0o700)
    assert list(folder.iterdir()) == []


def test_stale_temporary_files_of_the_output_are_removed(tmp_path):
    target = tmp_path / "out.txt"
    stale = [tmp_path / ".out.txt.k3j_x0qz.tmp", tmp_path / ".out.txt.aaaaaaaa.tmp"]
    others = [tmp_path / ".out.txt.notmine", tmp_path / ".other.txt.k3j_x0qz.tmp"]
    for p in stale + others:
        p.write_text("left by a killed writer")
    with atomic_text(target) as f:
        f.write("new")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [target.name] + [p.name for p in others]
    )


_HOLDER = """
import sys
from lsqi_prep.atomic import output_lock
with output_lock(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.read()
"""


def test_a_second_writer_is_refused_with_the_first_ones_pid(tmp_path):
    target = tmp_path / "out.txt"
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(target)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert holder.stdout.readline() == "locked\n"
        with pytest.raises(
            OutputError, match=rf"being written by another process \(pid {holder.pid}"
        ):
            with atomic_text(target) as f:
                f.write("second")
        assert not target.exists()
    finally:
        holder.communicate("", timeout=30)
    with atomic_text(target) as f:  # free again
        f.write("second")
    assert target.read_text() == "second"
    assert _leftovers(tmp_path) == []


def test_the_lock_is_reentrant_within_a_process(tmp_path):
    target = tmp_path / "out.txt"
    with output_lock(target), output_lock(target), atomic_text(target) as f:
        f.write("x")
    assert target.read_text() == "x"
    assert _leftovers(tmp_path) == []


_WRITER = """
import sys, time
from lsqi_prep.atomic import atomic_path
with atomic_path(sys.argv[1]) as tmp:
    with open(tmp, "wb") as f:
        f.write(b"x" * 1_000_000)
    print(tmp, flush=True)
    time.sleep(60)
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_during_a_write_leaves_no_temporary_file(tmp_path, sig):
    target = tmp_path / "out.txt"
    target.write_text("previous")
    proc = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(target)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    tmp = Path(proc.stdout.readline().strip())
    assert tmp.parent == tmp_path and tmp.stat().st_size == 1_000_000
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    # The signal still ends the process as it would have (SIGINT via KeyboardInterrupt).
    assert proc.returncode == -sig, err
    assert target.read_text() == "previous"
    assert _leftovers(tmp_path) == []


def test_signal_handlers_of_the_program_are_left_alone(tmp_path):
    code = textwrap.dedent(
        """
        import signal, sys
        from lsqi_prep.atomic import atomic_text
        def mine(*a):
            print("mine", flush=True)
        signal.signal(signal.SIGTERM, mine)
        with atomic_text(sys.argv[1]) as f:
            signal.raise_signal(signal.SIGTERM)
            f.write("done")
        assert signal.getsignal(signal.SIGTERM) is mine
        assert signal.getsignal(signal.SIGHUP) == signal.SIG_DFL
        """
    )
    target = tmp_path / "out.txt"
    r = subprocess.run(
        [sys.executable, "-c", code, str(target)], capture_output=True, text=True, cwd=ROOT
    )
    assert r.returncode == 0 and r.stdout == "mine\n", r.stderr
    assert target.read_text() == "done"


@pytest.fixture
def tiny_fs():
    """A 256 KiB tmpfs where this machine allows mounting one (else the test is skipped; the
    simulated full disk above runs everywhere)."""
    # Not under pytest's own temporary folder, which another pytest run may be cleaning.
    mnt = Path(tempfile.mkdtemp(prefix="lsqi-prep-tinyfs-"))
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        mnt.rmdir()
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=True)
        mnt.rmdir()


def test_build_onto_a_full_disk(tiny_fs):
    previous = tiny_fs / "T.h5"
    previous.write_bytes(b"previous table")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "lsqi_prep.cli",
            "build",
            "sample_fems/manifest.yaml",
            "-o",
            str(previous),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == f"lsqi-prep: error: no space left on device writing {previous}"
    assert previous.read_bytes() == b"previous table"
    assert sorted(p.name for p in tiny_fs.iterdir()) == ["T.h5"]
