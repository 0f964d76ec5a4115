"""Atomic file writing (nothing finished is ever half-written) and bounded reading.

Each writer produces a temporary file in the target's folder and moves it into
place with ``os.replace`` (atomic on POSIX and Windows). A write that fails for a full
disk, a quota, a read-only or forbidden folder or a file-size limit raises
:class:`OutputError`, which names the file (the CLI's exit 2). The file gets the
permissions an ordinary ``open`` would give (0666 less the umask), not the 0600
that :func:`tempfile.mkstemp` uses.

:func:`read_bounded` reads input files (scenarios, specs, settings) with a size
limit, from regular files only, so that ``/dev/zero`` or a FIFO given as a
scenario is refused at once instead of exhausting memory or blocking forever.
"""

from __future__ import annotations

import errno
import json
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: the largest input file read, bytes (scenarios, sweep and compare specs, viewer settings)
MAX_INPUT_BYTES = 16 * 1024 * 1024


class InputFileError(ValueError):
    """An input file that cannot be read as one (missing, not a regular file, too large)."""


class OutputError(OSError):
    """An output that cannot be written where it was asked for (a full disk, a quota, a
    read-only or forbidden folder, a file-size limit): the user's to fix (CLI exit 2),
    the message names the file."""

    def __str__(self) -> str:
        return str(self.strerror)


#: the errors of a write that the user's setup causes, not the program
_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM,
                 errno.EFBIG, errno.ENAMETOOLONG, errno.ENOTDIR, errno.EISDIR}


def output_error(path: str | os.PathLike[str], exc: OSError) -> OSError:
    """``exc`` as an :class:`OutputError` naming ``path`` when it is one the user's
    setup causes; otherwise ``exc`` itself."""
    if isinstance(exc, OutputError) or exc.errno not in _WRITE_ERRNOS:
        return exc
    out = OutputError(exc.errno, f"{path}: cannot write ({exc.strerror or exc})")
    out.filename = os.fspath(path)
    return out


def read_bounded(path: str | os.PathLike[str], limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the regular file ``path``, refusing anything over ``limit`` bytes.

    The file is opened non-blocking so that a FIFO (whose open would wait for a
    writer) is seen and refused by ``fstat``; the size is checked both before and
    while reading, because a file may grow after ``fstat`` and ``/proc`` files
    report size 0.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise InputFileError("file not found") from None
    except IsADirectoryError:
        raise InputFileError("expected a file, got a directory") from None
    except OSError as exc:
        raise InputFileError(f"cannot read file: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise InputFileError("expected a file, got a directory")
        if not stat.S_ISREG(st.st_mode):
            raise InputFileError("expected a regular file (not a device, FIFO or socket)")
        if st.st_size > limit:
            raise InputFileError(f"file is {st.st_size} bytes; at most {limit} bytes are read")
        chunks: list[bytes] = []
        got = 0
        while got <= limit:
            try:
                chunk = os.read(fd, min(1 << 20, limit + 1 - got))
            except OSError as exc:
                raise InputFileError(f"cannot read file: {exc.strerror or exc}") from None
            if not chunk:
                break
            chunks.append(chunk)
            got += len(chunk)
        if got > limit:
            raise InputFileError(f"file is larger than {limit} bytes, the most that is read")
        return b"".join(chunks)
    finally:
        os.close(fd)


def _default_mode() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to a temporary file in the same folder, flush it to disk, then
    ``os.replace`` it into place."""

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())

    return atomic_write_with(path, write)


def atomic_write_text(path: Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: Path, obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def atomic_write_with(path: Path, writer: Callable[[Path], None]) -> Path:
    """Let ``writer(tmp_path)`` produce the file (e.g. matplotlib, pyarrow), then move it."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    except OSError as exc:
        raise output_error(path, exc) from exc
    os.close(fd)
    try:
        writer(Path(tmp))
        os.chmod(tmp, _default_mode())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise output_error(path, exc) from exc
        raise
    return path
