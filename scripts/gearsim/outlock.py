"""One run per output folder: an exclusive ``flock`` on ``DIR/.gear.lock`` held for the run.

Two runs of the harness into the same ``--out`` folder at once would interleave their files
(blocks of two planes, ``.part`` rows of two branches). Every command that writes a folder
takes this lock after its inputs are checked and before it writes anything; a second run finds
it held and refuses at once with the folder and the first run's pid and command (written into
the lock file), changing nothing. The lock is the kernel's (``flock``, released when the process
ends however it ends, kill -9 included), so a lock file left by a killed run is simply taken
by the next one. The file is removed when the run ends (after the removal nobody can take the
stale inode: a taker checks that the path still names the file it locked), and a folder the
lock created for a run that wrote nothing is removed with it, so a refused run leaves the
folder as it was.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import pathlib
import sys
import time
from typing import Iterator

__all__ = ["LOCK_NAME", "FolderBusy", "out_lock"]

#: The lock file's name in the folder (the destination checks count it as the command's own).
LOCK_NAME = ".gear.lock"


class FolderBusy(RuntimeError):
    """Another run holds the folder's lock (``pid``, ``command`` as it wrote them)."""

    def __init__(self, folder: pathlib.Path, pid: int | None, command: str) -> None:
        self.folder, self.pid, self.command = folder, pid, command
        who = f"pid {pid}" if pid else "pid unknown"
        super().__init__(f"{folder}: another run ({who}{', ' + command if command else ''}) "
                         "is writing to this folder; wait until it ends or choose another "
                         "--out (nothing was changed)")


def _holder(fd: int) -> tuple[int | None, str]:
    """The pid and command the holder wrote (it writes them right after locking)."""
    for _ in range(20):
        try:
            text = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
        except OSError:
            text = ""
        if text:
            head, _, cmd = text.partition(" ")
            try:
                return int(head), cmd.strip()
            except ValueError:
                return None, text
        time.sleep(0.01)
    return None, ""


@contextlib.contextmanager
def out_lock(folder: str | os.PathLike, command: str = "") -> Iterator[pathlib.Path]:
    """Hold ``folder``'s lock (creating the folder if needed) for the ``with`` block; raises
    :class:`FolderBusy` at once if another run holds it."""
    folder = pathlib.Path(folder)
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            pid, cmd = _holder(fd) if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN) else (None, "")
            os.close(fd)
            if e.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise
            if created:
                with contextlib.suppress(OSError):
                    folder.rmdir()
            raise FolderBusy(folder, pid, cmd) from None
        # The holder before us may have removed the file after we opened it: lock the file
        # the path names now.
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        line = f"{os.getpid()} {command or ' '.join(sys.argv[:2])}\n"
        os.pwrite(fd, line.encode(), 0)
        yield folder
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)  # while still locked: the next run creates a fresh file
        os.close(fd)
        if created:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if the run left it empty
