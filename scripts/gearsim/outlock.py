"""One run per output folder: an exclusive ``flock`` on the ``--out`` folder, held for the run.

Two runs of the harness into the same ``--out`` folder at once would interleave their files
(blocks of two planes, ``.part`` rows of two branches). Every command that writes a folder
takes this lock after its inputs are checked and before it writes anything; a second run finds
it held and refuses at once, naming the folder and the first run's pid and command line, and
changes nothing. The lock is taken on the folder itself (``flock`` on its directory
descriptor), not on a file in it: the kernel releases it when the process ends however it ends
(kill -9 included), and nothing is left behind in the folder, which therefore holds only the
command's own files. The holder's pid is the kernel's record of the lock (``/proc/locks``,
matched by the folder's device and inode), its command line ``/proc/PID/cmdline``. A folder the
lock created for a run that wrote nothing is removed when the run ends, so a refused run
leaves the file system as it was.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import pathlib
from typing import Iterator

__all__ = ["FolderBusy", "out_lock", "holder"]


class FolderBusy(RuntimeError):
    """Another run holds the folder's lock (``pid`` and ``command`` as the kernel says)."""

    def __init__(self, folder: pathlib.Path, pid: int | None, command: str) -> None:
        self.folder, self.pid, self.command = folder, pid, command
        who = f"pid {pid}" if pid else "pid unknown"
        super().__init__(f"{folder}: another run ({who}{', ' + command if command else ''}) "
                         "is writing to this folder; wait until it ends or choose another "
                         "--out (nothing was changed)")


def holder(folder: str | os.PathLike) -> tuple[int | None, str]:
    """(pid, command line) of the process holding an exclusive flock on ``folder`` (None, ""
    if none is found: no such lock, or no ``/proc``)."""
    try:
        st = os.stat(folder)
        with open("/proc/locks", encoding="ascii", errors="replace") as f:
            lines = f.read().splitlines()
    except OSError:
        return None, ""
    want = (os.major(st.st_dev), os.minor(st.st_dev), st.st_ino)
    for line in lines:
        parts = line.split()
        # "1: FLOCK  ADVISORY  WRITE 1234 fe:00:7106257 0 EOF" ("->" marks a waiter)
        if len(parts) < 6 or parts[1] != "FLOCK" or "->" in parts:
            continue
        try:
            major, minor, ino = parts[5].split(":")
            got = (int(major, 16), int(minor, 16), int(ino))
            pid = int(parts[4])
        except ValueError:
            continue
        if got == want:
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    argv = f.read().split(b"\0")
                command = " ".join(a.decode("utf-8", "replace") for a in argv if a)
            except OSError:
                command = ""
            return pid, command
    return None, ""


@contextlib.contextmanager
def out_lock(folder: str | os.PathLike) -> Iterator[pathlib.Path]:
    """Hold ``folder``'s lock (creating the folder if needed) for the ``with`` block; raises
    :class:`FolderBusy` at once if another run holds it."""
    folder = pathlib.Path(folder)
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as e:
        os.close(fd)
        if e.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
            raise
        pid, command = holder(folder)
        raise FolderBusy(folder, pid, _short(command)) from None
    try:
        yield folder
    finally:
        os.close(fd)  # releases the lock
        if created:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if the run left it empty


def _short(command: str) -> str:
    """The holder's command line from ``gear`` on (the interpreter and paths before it
    dropped), at most 120 characters."""
    words = command.split()
    for i, w in enumerate(words):
        base = os.path.basename(w)
        if base == "gear" or w == "gearsim":
            command = " ".join(["gear", *words[i + 1:]])
            break
    command = " ".join(command.split())  # one line
    return command if len(command) <= 120 else command[:117] + "…"
