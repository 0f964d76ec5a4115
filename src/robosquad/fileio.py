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

:class:`ArrayArchive` reads a zip of ``.npy`` arrays (checkpoints, ``np.savez`` files
such as learned policies) as data only: no pickle, no array of Python objects, no
member that unpacks to more than the caller allows (a zip bomb is refused from the
sizes its directory declares, before anything is inflated, and each member is read
with a cap in case the directory lies), no array whose header claims more data than
its member holds.
"""

from __future__ import annotations

import errno
import json
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

if TYPE_CHECKING:
    import numpy as np

#: the largest input file read, bytes (scenarios, sweep and compare specs, viewer settings)
MAX_INPUT_BYTES = 16 * 1024 * 1024


class InputFileError(ValueError):
    """An input file that cannot be read as one (missing, not a regular file, too large)."""


class ArchiveError(ValueError):
    """An archive of arrays that is not one this program reads (the message says what is
    wrong; the caller names the file)."""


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


class ArrayArchive:
    """A zip archive of ``.npy`` arrays (and other members, as bytes), read as data.

    ``data`` is the whole file (read with :func:`read_bounded`). Refused with an
    :class:`ArchiveError`: anything that is not a zip archive (a pickle among them),
    members compressed when ``compressed`` is false, or whose declared sizes add up to
    more than ``max_unpacked`` bytes (checked on the archive's directory, before any
    member is read), a member that holds more than it declares, an array of Python
    objects, an ``.npy`` header that claims more or less data than its member holds.
    """

    def __init__(self, data: bytes, *, max_unpacked: int, compressed: bool = True) -> None:
        import io
        import zipfile

        if data[:4] != b"PK\x03\x04":
            raise ArchiveError("expected a zip archive of arrays (this is not one; pickles "
                               "are not read)")
        try:
            self._zip = zipfile.ZipFile(io.BytesIO(data))
        except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
            raise ArchiveError(f"not a readable zip archive ({exc})") from None
        allowed = {zipfile.ZIP_STORED} | ({zipfile.ZIP_DEFLATED} if compressed else set())
        self.members = {i.filename: i for i in self._zip.infolist()}
        total = 0
        for i in self.members.values():
            if i.compress_type not in allowed:
                how = "compressed" if not compressed else "compressed in a way not read"
                raise ArchiveError(f"member {i.filename!r} is {how} (members are read stored "
                                   f"as is{'' if not compressed else ' or deflated'})")
            if i.compress_type == zipfile.ZIP_STORED and i.file_size > len(data):
                raise ArchiveError(f"member {i.filename!r} is larger than the file")
            total += i.file_size
            if total > max_unpacked:
                raise ArchiveError(f"the members unpack to more than {max_unpacked} bytes "
                                   f"(member {i.filename!r} declares {i.file_size})")

    def read(self, name: str, limit: int | None = None) -> bytes:
        """The bytes of member ``name``: at most what its entry declares (and ``limit``),
        read in pieces, so that a member that holds more is refused, not inflated."""
        import zipfile

        info = self.members.get(name)
        if info is None:
            raise ArchiveError(f"no member {name!r}")
        cap = info.file_size if limit is None else min(info.file_size, limit)
        if info.file_size > cap:
            raise ArchiveError(f"member {name!r} declares {info.file_size} bytes; at most "
                               f"{cap} are read")
        chunks: list[bytes] = []
        got = 0
        try:
            with self._zip.open(info) as fh:
                while True:
                    chunk = fh.read(min(1 << 20, cap + 1 - got))
                    if not chunk:
                        break
                    got += len(chunk)
                    if got > cap:
                        raise ArchiveError(f"member {name!r} holds more than the {cap} bytes "
                                           "it declares")
                    chunks.append(chunk)
        except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
            if isinstance(exc, ArchiveError):
                raise
            raise ArchiveError(f"member {name!r} cannot be read ({exc})") from None
        if got != info.file_size:
            raise ArchiveError(f"member {name!r} holds {got} bytes, its entry declares "
                               f"{info.file_size}")
        return b"".join(chunks)

    def array(self, member: str, name: str | None = None) -> np.ndarray:
        """The ``.npy`` member ``member`` as an array (``name``: what messages call it)."""
        return npy_array(self.read(member), member if name is None else name)

    def close(self) -> None:
        self._zip.close()

    def __enter__(self) -> ArrayArchive:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def npy_array(raw: bytes, name: str) -> np.ndarray:
    """One ``.npy`` file's bytes as an array, its header checked against its length
    before anything is allocated (a header may claim any shape); no Python objects."""
    import io

    import numpy as np

    fh = io.BytesIO(raw)
    try:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise ValueError(f"npy format version {version} is not read")
    except ValueError as exc:
        raise ArchiveError(f"array {name!r}: {exc}") from None
    if dtype.hasobject:
        raise ArchiveError(f"array {name!r} holds Python objects (they are not read)")
    count = 1
    for d in shape:
        count *= int(d)
    held = len(raw) - fh.tell()
    if count * dtype.itemsize != held:
        raise ArchiveError(f"array {name!r}: its header says {list(shape)} {dtype}, the "
                           f"member holds {held} bytes of data (truncated or padded)")
    fh.seek(0)
    try:
        a = np.lib.format.read_array(fh, allow_pickle=False)
    except ValueError as exc:
        raise ArchiveError(f"array {name!r}: {exc}") from None
    return np.asarray(a)


def _default_mode() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to a temporary file in the same folder, flush it to disk, then
    ``os.replace`` it into place."""
    with atomic_open(path) as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path: Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: Path, obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def atomic_write_with(path: Path, writer: Callable[[Path], None]) -> Path:
    """Let ``writer(tmp_path)`` produce the file (e.g. matplotlib, pyarrow), then move it."""
    with _staged(path) as tmp:
        writer(tmp)
    return Path(path)


@contextmanager
def atomic_open(path: str | os.PathLike[str]) -> Iterator[BinaryIO]:
    """A binary file to write, under a temporary name beside ``path``; flushed to disk
    and moved to ``path`` when the block ends, deleted if the block raises (for writers
    that stream into an open file, such as MCAP's)."""
    with _staged(path) as tmp, open(tmp, "wb") as fh:
        yield fh
        fh.flush()
        os.fsync(fh.fileno())


@contextmanager
def _staged(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path``, moved onto it when the block ends without an
    error and removed otherwise; a write error the user's setup causes is an
    :class:`OutputError` naming ``path``."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    except OSError as exc:
        raise output_error(path, exc) from exc
    os.close(fd)
    try:
        yield Path(tmp)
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
