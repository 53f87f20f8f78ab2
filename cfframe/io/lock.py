"""One run per output directory: an advisory lock file held for the whole run.

``RunLock(directory)`` creates ``directory/.cfframe.lock`` holding the owner's pid and host
and locks it with ``flock``; the kernel releases the lock when the process ends, however
it ends, so a lock file left behind by a killed run (``kill -9``) is stale and is taken
over by the next run.  Where the file system has no ``flock``, the pid in the file
decides: a lock of a process that no longer exists on this host is taken over.
"""

from __future__ import annotations

import contextlib
import errno
import os
import socket
from pathlib import Path

from ..errors import RunDirectoryError

__all__ = ["RunLock", "LOCK_NAME"]

LOCK_NAME = ".cfframe.lock"

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _owner(path: Path) -> tuple[int | None, str]:
    try:
        text = path.read_text(errors="replace").split()
    except OSError:
        return None, ""
    pid = int(text[0]) if text and text[0].isdigit() else None
    return pid, (text[1] if len(text) > 1 else "")


class RunLock:
    """``with RunLock(dir):`` or ``acquire()`` / ``release()``; a second holder of the same
    directory (another process, or another ``RunLock`` in this one) gets a
    :class:`~cfframe.errors.RunDirectoryError` naming the lock file."""

    def __init__(self, directory: str | os.PathLike):
        self.path = Path(directory) / LOCK_NAME
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def _refuse(self, pid, host) -> RunDirectoryError:
        who = f"pid {pid}" + (f" on {host}" if host else "") if pid else "another process"
        return RunDirectoryError(
            f"output directory {str(self.path.parent)!r} is in use by another cfframe run "
            f"({who}; lock file {str(self.path)!r}); wait for it to end or use another --out")

    def acquire(self) -> RunLock:
        if self._fd is not None:
            return self
        for _ in range(10):  # retried only if the file is replaced while we lock it
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                name = errno.errorcode.get(exc.errno, "") if exc.errno else ""
                raise RunDirectoryError(f"cannot create the lock file {str(self.path)!r}: "
                                        f"{exc.strerror or exc}{f' ({name})' if name else ''}"
                                        ) from None
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError as exc:
                    os.close(fd)
                    if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                        raise self._refuse(*_owner(self.path)) from None
                    self._fallback()  # no flock on this file system: the pid decides
                    fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:  # the file we locked must still be the one at the path
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            try:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
                os.fsync(fd)
            except OSError as exc:  # a full disk or quota: the directory cannot be used
                os.close(fd)
                name = errno.errorcode.get(exc.errno, "") if exc.errno else ""
                raise RunDirectoryError(f"cannot write the lock file {str(self.path)!r}: "
                                        f"{exc.strerror or exc}{f' ({name})' if name else ''}"
                                        ) from None
            self._fd = fd
            return self
        raise self._refuse(*_owner(self.path))

    def _fallback(self) -> None:
        pid, host = _owner(self.path)
        if pid is not None and pid != os.getpid() and host in ("", socket.gethostname()) \
                and _pid_alive(pid):
            raise self._refuse(pid, host)

    def release(self) -> None:
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)
        with contextlib.suppress(OSError):
            os.close(self._fd)
        self._fd = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
