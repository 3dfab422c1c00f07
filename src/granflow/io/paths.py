"""Output paths checked before any work, and a lock on an output folder.

``check_output_dir`` and ``check_output_file`` refuse (``InputError``: one line, exit 2) an
output that could not be written: a file where a folder is wanted (or the other way round), a
folder inside a file, a broken link, a folder that cannot be written to. They create nothing:
a folder that does not exist yet is judged by the nearest folder above it that does.

``OutputLock`` holds a folder for one run (``fcntl.flock`` on ``<folder>/.granflow.lock``,
which holds the holder's pid and host). A second run into the same folder is refused, naming
the folder and the holder; a lock left by a run that died (the kernel releases ``flock`` with
the process) is taken over with a message.
"""
from __future__ import annotations

import os
import socket
import sys
import tempfile
from pathlib import Path

from granflow.errors import InputError

__all__ = ["check_output_dir", "check_output_file", "OutputLock", "LOCK_NAME"]

LOCK_NAME = ".granflow.lock"


def _probe_writable(folder: Path, flag: str, raw: str) -> None:
    """Create and remove a file in ``folder`` (a real test: permissions, read-only mounts)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".granflow-probe-", dir=folder)
    except OSError as exc:
        where = "folder" if folder == Path(raw) else f"folder {str(folder)!r}"
        raise InputError(f"{flag} {raw!r}: {where} is not writable ({exc.strerror}); "
                         "give a folder you can write to") from None
    os.close(fd)
    os.unlink(probe)


def check_output_dir(path, flag: str = "-o", shown=None) -> Path:
    """Refuse ``path`` unless it is a writable folder or one that can be created; creates nothing.

    ``shown``: the path as the user gave it (``path`` may be a folder below it), for the message.
    """
    raw = str(path) if shown is None else str(shown)   # as typed: Path() drops a trailing slash
    path, shown = Path(path), Path(raw)
    name = "" if path == shown else f"{str(path)!r} "
    if path.is_symlink() and not path.exists():
        raise InputError(f"{flag} {raw!r}: {name}is a broken link; give a folder")
    if path.exists():
        if not path.is_dir():
            raise InputError(f"{flag} {raw!r}: {name}is a file, expected a folder" +
                             (" (or a name that does not exist yet)" if not name else ""))
        _probe_writable(path, flag, raw)
        return path
    above = path.parent
    while True:
        if above.is_symlink() and not above.exists() and above == shown:
            raise InputError(f"{flag} {raw!r}: is a broken link; give a folder")
        if above.is_symlink() and not above.exists():
            raise InputError(f"{flag} {raw!r}: {str(above)!r} is a broken link; give a folder")
        if above.exists() or above.parent == above:
            break
        above = above.parent
    if not above.exists():
        raise InputError(f"{flag} {raw!r}: no existing folder above it")
    if not above.is_dir() and above == shown:
        raise InputError(f"{flag} {raw!r}: is a file, expected a folder (or a name that does not exist yet)")
    if not above.is_dir():
        raise InputError(f"{flag} {raw!r}: {str(above)!r} is a file, a folder cannot be created inside it")
    _probe_writable(above, flag, raw)
    return path


def check_output_file(path, flag: str = "-o", shown=None) -> Path:
    """Refuse ``path`` unless a file can be written there (its folder checked as above)."""
    raw = str(path) if shown is None else str(shown)
    path, shown = Path(path), Path(raw)
    name = "" if path == shown else f"{str(path)!r} "
    if path.is_dir():
        raise InputError(f"{flag} {raw!r}: {name}is a folder, expected a file name")
    if raw.endswith(("/", os.sep)) and path == shown:
        raise InputError(f"{flag} {raw!r}: ends in '/', which names a folder; expected a file name")
    check_output_dir(path.parent, flag, raw)
    return path


class OutputLock:
    """``with OutputLock(folder):`` holds ``folder`` for this process (module docstring).

    Creates the folder (and the folders above it that are missing); on leaving, removes the
    lock file and the folders it created that are still empty (a run refused after the lock,
    e.g. on a bad checkpoint, leaves nothing behind).
    """

    def __init__(self, folder, flag: str = "-o"):
        self.folder = Path(folder)
        self.flag = flag
        self.path = self.folder / LOCK_NAME
        self._fd = None
        self._created: list[Path] = []

    # the holder as written into the lock file
    @staticmethod
    def _me() -> str:
        return f"{os.getpid()} {socket.gethostname()}"

    def acquire(self) -> "OutputLock":
        import fcntl

        missing = []
        p = self.folder.absolute()
        while not p.exists() and p.parent != p:
            missing.append(p)
            p = p.parent
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{self.flag} {str(self.folder)!r}: cannot create the folder ({exc.strerror})") from None
        self._created = missing  # deepest first
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                self._cleanup_dirs()
                raise InputError(f"{self.flag} {str(self.folder)!r}: cannot create the lock file "
                                 f"{LOCK_NAME} ({exc.strerror})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = _read_fd(fd)
                os.close(fd)
                self._cleanup_dirs()
                pid, _, host = holder.partition(" ")
                who = f"pid {pid}" + (f" on {host}" if host else "") if pid else "a process that is starting"
                raise InputError(f"{self.flag} {str(self.folder)!r}: folder is in use by another granflow run "
                                 f"({who}, lock file {str(self.path)!r}); wait for it to end or give another "
                                 "folder") from None
            # the file we locked must still be the one under the name (a holder that was ending
            # may have removed it between our open and our lock): else try again
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        old = _read_fd(fd)
        if old and old.split(" ")[0] != str(os.getpid()):
            pid, _, host = old.partition(" ")
            where = f" on {host}" if host else ""
            print(f"granflow: note: {str(self.folder)!r}: taking over the lock left by pid {pid}{where}, "
                  "which is no longer running", file=sys.stderr)
        os.lseek(fd, 0, os.SEEK_SET)
        os.ftruncate(fd, 0)
        os.write(fd, self._me().encode())
        os.fsync(fd)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self._fd)  # closing releases the flock
        self._fd = None
        self._cleanup_dirs()

    def _cleanup_dirs(self):
        for d in self._created:  # deepest first; only folders still empty
            try:
                d.rmdir()
            except OSError:
                break
        self._created = []

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
        return False


def _read_fd(fd) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        return os.read(fd, 200).decode(errors="replace").strip()
    except OSError:
        return ""
