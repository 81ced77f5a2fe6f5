"""Atomic file writes: a reader sees the old file or the complete new one, never half of one.

Every result the package writes (recordings, figures, animations, reports, benchmark JSON)
goes through :func:`atomic_path`: the data is written to a temporary file in the target's
directory, flushed to disk, given the target's permissions and renamed over the target with
``os.replace``; on any error the temporary file is removed and the old target is left untouched.

Permissions follow the process's umask, as for a file created with ``open``: a new file gets
``0o666 & ~umask`` (``rw-r--r--`` under the usual umask 022) and a new result directory
``0o777 & ~umask`` (:func:`new_directory_mode`); a replaced file keeps its old mode.

A target that cannot be written at all (its directory cannot be created because part of the
path is a regular file, or permission is denied) raises :class:`WriteError`, whose message
names the target and the reason in one line, before any data is produced.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "WriteError",
    "atomic_path",
    "current_umask",
    "make_directories",
    "new_directory_mode",
    "new_file_mode",
    "write_bytes_atomic",
    "write_error",
    "write_text_atomic",
]

_UMASK_LOCK = threading.Lock()


class WriteError(OSError):
    """A result cannot be written where asked.

    ``str(error)`` is ``"cannot write PATH: REASON"``, e.g. ``"cannot write out/run: out is a
    file, not a directory"``.

    Attributes:
        path: the target that cannot be written.
        reason: why, naming the path component at fault.
    """

    def __init__(self, path: str | os.PathLike[str], reason: str) -> None:
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"cannot write {self.path}: {reason}")

    def __str__(self) -> str:  # OSError's own str() would prefix "[Errno ...]"
        return f"cannot write {self.path}: {self.reason}"


def current_umask() -> int:
    """The process's file mode creation mask (e.g. ``0o022``).

    Read by setting and restoring it (POSIX offers no read-only call); a lock keeps two
    threads of this package from interleaving, other threads may see 0o022 for that instant.
    """
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def new_file_mode() -> int:
    """Permission bits of a newly created file: ``0o666 & ~umask``."""
    return 0o666 & ~current_umask()


def new_directory_mode() -> int:
    """Permission bits of a newly created directory: ``0o777 & ~umask``."""
    return 0o777 & ~current_umask()


def _blocking_file(path: Path) -> Path | None:
    """The first existing component of ``path`` (from the root down) that is not a directory."""
    for part in reversed((path, *path.parents)):
        if part.exists() and not part.is_dir():
            return part
    return None


def _nearest_existing(path: Path) -> Path:
    """The deepest existing directory among ``path`` and its parents."""
    for part in (path, *path.parents):
        if part.is_dir():
            return part
    return Path(".")


def write_error(exc: OSError, target: Path, directory: Path) -> WriteError:
    """``exc`` (raised while making ``directory`` or a file in it for ``target``) as a
    :class:`WriteError` naming the component at fault."""
    if isinstance(exc, (FileExistsError, NotADirectoryError)) or exc.errno in (errno.EEXIST, errno.ENOTDIR):
        blocker = _blocking_file(directory)
        if blocker is not None:
            return WriteError(target, f"{blocker} is a file, not a directory")
    if isinstance(exc, PermissionError):
        return WriteError(target, f"permission denied in {_nearest_existing(directory)}")
    return WriteError(target, exc.strerror or str(exc))


def make_directories(directory: str | os.PathLike[str], target: str | os.PathLike[str] | None = None) -> Path:
    """``mkdir -p directory``; returns it as a Path.

    Args:
        directory: the directory to create (with its parents) if missing.
        target: what the directory is for, named in the error (default: ``directory``).

    Raises:
        WriteError: the directory cannot be created (a component is a regular file,
            permission denied, read-only file system, ...).
    """
    path = Path(directory)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(exc, Path(target if target is not None else path), path) from None
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on a clean exit it replaces ``path``.

    Parent directories are created. ``suffix`` is the temporary file's suffix (some writers
    pick the format from it).

    Raises:
        WriteError: ``path``'s directory cannot be created or written to (raised before the
            block runs).
    """
    target = Path(path)
    directory = make_directories(target.parent if str(target.parent) else Path("."), target)
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=directory)
    except OSError as exc:
        raise write_error(exc, target, directory) from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, target.stat().st_mode & 0o777 if target.exists() else new_file_mode())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    with contextlib.suppress(OSError):  # make the rename durable (POSIX; best effort)
        dir_fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)
