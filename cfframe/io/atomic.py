"""Atomic file replacement: write to a temporary file, flush + fsync, rename.

An HDF5 output is built in memory (h5py's ``core`` driver, no backing store) and its
image is written to a temporary file beside the target with plain ``os.write``, fsync'ed
and renamed over the target.  HDF5 itself never touches the disk, so a full disk, a quota
or a file-size limit (ENOSPC, EDQUOT, EFBIG) or a read-only directory (EROFS, EACCES) is
one clean ``OSError`` of the write -- not a half-flushed HDF5 file whose library state
breaks the next write or the interpreter's exit -- and is reported as
:class:`~cfframe.errors.OutputWriteError` naming the file.  The temporary file is removed
and the previous version of the target (the last checkpoint) is left as it was.  The
price is memory: the file's image is held twice while it is written (a 10^6-particle
checkpoint: 2 x 144 MB).

The temporary file (``.NAME.XXXXXXXX.tmp``; ``mkstemp`` creates it 0600) is given at once
the mode any new file gets, 0666 less the process umask, so outputs are as readable as the
``scene.toml`` beside them.  A writer killed outright leaves its temporary file behind;
:func:`remove_stale_temporaries` (called by a run that holds the directory's lock) removes
them, and nothing ever reads one.
"""

from __future__ import annotations

import contextlib
import errno as errno_mod
import os
import re
import tempfile
from pathlib import Path

import h5py

from ..errors import OutputWriteError

__all__ = ["atomic_h5", "atomic_write_bytes", "atomic_write_text", "default_file_mode",
           "disk_errno", "output_write_error", "remove_stale_temporaries", "is_temporary",
           "TMP_SUFFIX", "DISK_ERRNOS", "FULL_ERRNOS"]

TMP_SUFFIX = ".tmp"
#: errno values that mean "this file cannot be written here" (full disk or quota, a file
#: size limit, a read-only or forbidden directory), whatever the code that hit them
DISK_ERRNOS = frozenset(getattr(errno_mod, n) for n in
                        ("ENOSPC", "EDQUOT", "EFBIG", "EROFS", "EACCES", "EPERM")
                        if hasattr(errno_mod, n))
_CORE_BLOCK = 1 << 22  # the in-memory image grows in 4 MiB blocks
_TMP_RE = re.compile(r"^\..+\.[A-Za-z0-9_]{6,}" + re.escape(TMP_SUFFIX) + "$")


def default_file_mode() -> int:
    """0666 less the umask: the mode ``open(path, "w")`` gives a new file."""
    try:  # Linux: read it without changing it (os.umask sets it, racing other threads)
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


#: the errno values that can only come from a write (EACCES, EPERM can be a read's too)
FULL_ERRNOS = frozenset(getattr(errno_mod, n) for n in ("ENOSPC", "EDQUOT", "EFBIG", "EROFS")
                        if hasattr(errno_mod, n))


def disk_errno(exc: BaseException, *, writes_only: bool = False) -> int | None:
    """The errno of a failed write in ``exc`` if it is one of :data:`DISK_ERRNOS` (with
    ``writes_only``: of :data:`FULL_ERRNOS`): an ``OSError``'s own, or the ``errno = N``
    HDF5 puts in the text of the ``RuntimeError`` or ``OSError`` h5py raises for a write it
    could not do; else None."""
    code = getattr(exc, "errno", None) if isinstance(exc, OSError) else None
    if not code and isinstance(exc, (OSError, RuntimeError)):
        m = re.search(r"errno = (\d+)", str(exc))
        code = int(m.group(1)) if m else None
    return code if code in (FULL_ERRNOS if writes_only else DISK_ERRNOS) else None


def output_write_error(path, exc: OSError | int, what: str = "") -> OutputWriteError:
    """One line: which file could not be written, why (strerror and errno name) and what
    is left (the previous version of the file, if there is one, is intact)."""
    path = Path(path)
    code = exc if isinstance(exc, int) else (getattr(exc, "errno", None) or disk_errno(exc))
    why = os.strerror(code) if code else (getattr(exc, "strerror", None) or str(exc))
    name = errno_mod.errorcode.get(code, "") if code else ""
    kept = (f"the previous {path.name} is intact" if path.is_file()
            else f"no {path.name} was written")
    return OutputWriteError(f"cannot write {what or path.name} {str(path)!r}: {why}"
                            f"{f' ({name})' if name else ''}; {kept}", path, code)


def _write_all(fd: int, data) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        if n <= 0:  # pragma: no cover - os.write raises rather than returning 0
            raise OSError(errno_mod.EIO, "short write")
        view = view[n:]


def _fsync_dir(directory: Path) -> None:
    try:
        dfd = os.open(directory, os.O_DIRECTORY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:  # some file systems do not allow fsync on directories
        pass


def _temporary(path: Path) -> tuple[int, str]:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=path.parent)
    try:
        os.fchmod(fd, default_file_mode())
    except BaseException:
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return fd, tmp


def _commit(fd: int, tmp: str, path: Path, data) -> None:
    """Write ``data`` into the open temporary file, fsync, close, rename over ``path``."""
    try:
        _write_all(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, what: str = "") -> Path:
    """Write ``data`` to ``path`` atomically (the file appears whole or not at all); a
    write that fails for want of space or permission raises
    :class:`~cfframe.errors.OutputWriteError` and leaves the old file as it was."""
    path = Path(path)
    try:
        fd, tmp = _temporary(path)
    except OSError as exc:
        raise output_write_error(path, exc, what) from None
    try:
        _commit(fd, tmp, path, data)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise output_write_error(path, exc, what) from None
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str, what: str = "") -> Path:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"), what)


@contextlib.contextmanager
def atomic_h5(path: str | os.PathLike, what: str = ""):
    """``with atomic_h5(path) as f:`` writes an HDF5 file that appears whole or not at all.

    ``f`` is an in-memory HDF5 file; its image is written to disk when the block ends
    without an exception.  A write that fails for want of space or permission raises
    :class:`~cfframe.errors.OutputWriteError` (``what`` names the file in its message);
    the temporary file is removed either way and the old ``path`` is untouched."""
    path = Path(path)
    try:
        fd, tmp = _temporary(path)
    except OSError as exc:
        raise output_write_error(path, exc, what) from None
    f = None
    committing = False
    try:
        f = h5py.File(f"{tmp}.image", "w", driver="core", backing_store=False,
                      block_size=_CORE_BLOCK)
        yield f
        f.flush()
        image = f.id.get_file_image()
        f.close()
        f = None
        committing, owned, fd = True, fd, None
        _commit(owned, tmp, path, image)  # closes the descriptor whatever happens
    except BaseException as exc:
        if f is not None:
            with contextlib.suppress(Exception):
                f.close()
        if fd is not None:
            with contextlib.suppress(OSError):
                os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, OutputWriteError) \
                and (committing or disk_errno(exc)):
            raise output_write_error(path, exc, what) from None
        raise


def is_temporary(name: str) -> bool:
    """Whether a file name is one of the atomic writer's temporary files."""
    return bool(_TMP_RE.match(name))


def remove_stale_temporaries(directory: str | os.PathLike) -> list[Path]:
    """Remove the temporary files a killed writer left in ``directory`` (call it only while
    holding the directory's run lock: no live writer of this package is then writing
    there).  Returns the removed paths."""
    removed = []
    directory = Path(directory)
    if not directory.is_dir():
        return removed
    for p in directory.iterdir():
        if is_temporary(p.name) and p.is_file():
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p)
    return removed
