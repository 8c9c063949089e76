"""File output helpers: every write is atomic (temporary file in the same folder, then rename).

A crash or a kill during a write leaves the previous version of the file intact and
never a half-written one. Files get the permissions a plain ``open()`` would give them
(``0o666`` less the process umask), not the private mode of a temporary file.

A failed write (a full disk: ``ENOSPC``; a file-size limit: ``EFBIG``; an I/O error) raises
:class:`OSError` naming the destination (not the temporary file, which is removed), so the
command line reports it as one line with the path. Every file a run writes is opened by
:func:`_open`, the lowest write layer: the tests inject a full disk there
(``tests/test_disk_full.py``).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any, BinaryIO, Iterator

#: Buffer of :func:`atomic_file` (large arrays bypass it and go out in one ``write``).
BUFFER = 1 << 20


def _umask() -> int:
    """The process umask (read by setting it and restoring it at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _open(path: Path, append: bool = False) -> io.RawIOBase:
    """Open ``path`` for writing (truncated, or for appending), unbuffered: each ``write`` is one system call."""
    return open(path, "ab" if append else "wb", buffering=0)


def _naming(exc: OSError, path: Path, tmp: Path | None = None) -> OSError:
    """Give ``exc`` the file name ``path`` where it names none or only the temporary file ``tmp``."""
    if exc.filename is None or (tmp is not None and str(exc.filename) == str(tmp)):
        exc.filename = str(path)
        exc.filename2 = None
    return exc


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically.

    Parameters
    ----------
    path : path-like
        Final destination.
    suffix : str, optional
        Suffix of the temporary file (some writers pick the format from it);
        default: the destination's suffix.

    Yields
    ------
    pathlib.Path
        Where to write. Removed if the block raises.

    Raises
    ------
    OSError
        The write failed (e.g. the disk is full); its ``filename`` is ``path``. The previous
        version of ``path`` is left as it was.
    """
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=suffix if suffix is not None else dest.suffix,
                                   dir=dest.parent)
        os.close(fd)
        tmp_path = Path(tmp)
        yield tmp_path
        with open(tmp_path, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp creates 0600 files
        os.replace(tmp_path, dest)
    except BaseException as exc:
        if tmp_path is not None:
            with contextlib.suppress(FileNotFoundError):
                tmp_path.unlink()
        if isinstance(exc, OSError):
            _naming(exc, dest, tmp_path)
        raise


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Yield a binary file to write; on success it replaces ``path`` atomically (:func:`atomic_path`).

    Parameters
    ----------
    path : path-like
        Final destination.

    Yields
    ------
    file object
        Buffered, binary, opened by :func:`_open`. If the block raises, the file is
        closed and removed and ``path`` is left as it was.

    Raises
    ------
    OSError
        The write failed; its ``filename`` is ``path``.
    """
    with atomic_path(path) as tmp:
        fh = io.BufferedWriter(_open(tmp), BUFFER)
        try:
            yield fh
            fh.close()  # flushes: a full disk shows here at the latest
        except BaseException:
            with contextlib.suppress(Exception):  # the buffer is lost anyway; keep the first error
                fh.close()
            raise


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Atomically write ``data`` to ``path``."""
    with atomic_file(path) as fh:
        fh.write(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Atomically write ``text`` (UTF-8) to ``path``."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Atomically write ``obj`` as indented JSON."""
    return write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def append_text(path: str | os.PathLike, text: str) -> None:
    """Append ``text`` (UTF-8) to ``path``, all of it or nothing.

    Not atomic against a kill (a killed process can leave part of the text), but a failed
    write (a full disk) truncates the file back to its length before the call and raises
    :class:`OSError` naming ``path``.
    """
    dest = Path(path)
    data = memoryview(text.encode("utf-8"))
    try:
        fh = _open(dest, append=True)
    except OSError as exc:
        raise _naming(exc, dest)
    with fh:
        start = os.fstat(fh.fileno()).st_size
        try:
            while data:
                data = data[fh.write(data):]
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(fh.fileno(), start)
            raise _naming(exc, dest)
