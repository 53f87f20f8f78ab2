"""One task of a sweep, as a Dask worker runs it: ``cfframe run`` (or ``cfframe
qe-sequence``) in a child process, pinned to the sweep's thread count, watched for its
time and memory limits, its outcome written to ``tasks/<id>.json``.

The child is an ordinary command line: its run directory ``tasks/<id>/`` is what
``cfframe run`` writes anywhere, and ``tasks/<id>.json`` records the command, so a task is
reproduced by that command alone.  A child is used (not the worker's own interpreter) so
that a task over its time or memory limit can be stopped without losing the worker, and
so that a crash of the task is a failed task, not a dead worker.  On Linux the child is
also ended when its worker dies (``PR_SET_PDEATHSIG``), so no task outlives its sweep.

The record (``tasks/<id>.json``, written atomically) holds ``status`` (``running``,
``done``, ``failed``), ``reason`` (``exit``: the command exited non-zero; ``timeout``;
``memory``; ``signal``: the child was killed; ``interrupted``: it exited 130 or 143 on
SIGINT or SIGTERM; ``worker``: the worker died), the exit code,
the error (one line, from the command's own message), the wall time, the attempt number
and, for a resumed run, the checkpoint step it resumed from.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["run_task", "read_record", "write_record", "write_text_atomic", "KILLED_REASONS",
           "THREAD_VARIABLES"]

#: failures after which a task's run directory is resumed from its checkpoint (the run was
#: stopped from outside, its state is sound); after any other failure it starts afresh
KILLED_REASONS = ("timeout", "memory", "signal", "worker", "interrupted")
#: environment variables that pin a child's BLAS/OpenMP/numba threads
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "NUMBA_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
_POLL = 0.25


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write a text file that appears whole or not at all (temporary file, fsync, rename)."""
    import tempfile

    from ..io.atomic import default_file_mode

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, default_file_mode())
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def write_record(path: str | os.PathLike, record: dict[str, Any]) -> None:
    import json

    write_text_atomic(path, json.dumps(record, indent=2, default=str) + "\n")


def read_record(path: str | os.PathLike) -> dict[str, Any] | None:
    """A task record, or None if there is none or it cannot be read."""
    import json

    try:
        rec = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) else None


def _pdeathsig():  # runs in the child between fork and exec
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG: end with the worker thread
    except (OSError, AttributeError):
        pass


def _rss(pid: int) -> int:
    """Resident memory of a process and its children (bytes; 0 once it is gone)."""
    import psutil

    try:
        p = psutil.Process(pid)
        procs = [p, *p.children(recursive=True)]
    except psutil.Error:
        return 0
    total = 0
    for q in procs:
        with contextlib.suppress(psutil.Error):
            total += q.memory_info().rss
    return total


def _stop(proc: subprocess.Popen, grace: float = 5.0) -> None:
    with contextlib.suppress(ProcessLookupError):
        proc.terminate()
    try:
        proc.wait(timeout=grace)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
        proc.wait()


def _error_line(log: Path, offset: int, code: int) -> str:
    """The command's own one-line message from this attempt's part of the log."""
    try:
        with log.open("rb") as fh:
            fh.seek(offset)
            lines = fh.read().decode("utf-8", "replace").splitlines()
    except OSError:
        return ""
    lines = [ln.strip() for ln in lines if ln.strip()]
    own = [ln for ln in lines if ln.startswith("cfframe") and ": warning:" not in ln
           and not ln.startswith("cfframe: output ")]
    if own:
        return own[0][:500]
    return (lines[-1] if lines else f"exit code {code} without a message")[:500]


def _checkpoint_step(run_dir: Path) -> int | None:
    ck = run_dir / "checkpoint.h5"
    if not ck.is_file():
        return None
    try:
        import h5py

        with h5py.File(ck, "r") as f:
            return int(f["run"].attrs["step"]) if "step" in f["run"].attrs \
                else int(f["run/step"][()])
    except Exception:  # noqa: BLE001 - only informative
        return None


def _worker_memory_limit() -> int:
    try:
        from distributed import get_worker

        return int(get_worker().memory_manager.memory_limit or 0)
    except (ImportError, ValueError, AttributeError):
        return 0


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Run one task (a dict made by the engine) to its end; returns its record.

    Keys of ``task``: ``id``, ``params``, ``argv`` (arguments after ``cfframe``), ``mode``
    (``fresh``, ``resume``, ``overwrite``), ``run_dir``, ``record``, ``log``, ``threads``,
    ``timeout`` (s, 0: none), ``memory_limit`` (bytes; 0: none; None: the worker's),
    ``command`` (the equivalent shell command, for the record), ``attempt``.
    """
    run_dir = Path(task["run_dir"])
    record_path = Path(task["record"])
    log = Path(task["log"])
    argv = list(task["argv"])
    mode = task.get("mode", "fresh")
    if mode == "resume":
        argv.append("--resume")
    elif mode == "overwrite":
        argv.append("--overwrite")
    threads = str(int(task.get("threads", 1)))
    env = dict(os.environ)
    env.update({v: threads for v in THREAD_VARIABLES})
    env["PYTHONUNBUFFERED"] = "1"
    mem_limit = task.get("memory_limit")
    if mem_limit is None:
        mem_limit = _worker_memory_limit()
    timeout = float(task.get("timeout") or 0.0)
    record: dict[str, Any] = {
        "id": task["id"], "params": task["params"], "command": task["command"],
        "argv": argv, "mode": mode, "attempt": int(task.get("attempt", 1)),
        "status": "running", "reason": None, "exit_code": None, "error": "",
        "host": socket.gethostname(), "pid": None, "threads": int(threads),
        "timeout": timeout, "memory_limit": int(mem_limit or 0),
        "resumed_from_step": _checkpoint_step(run_dir) if mode == "resume" else None,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "wall_time": None,
        "peak_memory_mb": None,
    }
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("ab") as fh:
        fh.write(f"=== attempt {record['attempt']} ({mode}) on {record['host']} "
                 f"{record['started']}: {task['command']}"
                 f"{' --resume' if mode == 'resume' else ''}"
                 f"{' --overwrite' if mode == 'overwrite' else ''}\n".encode())
        offset = fh.tell()
    t0 = time.monotonic()
    peak = 0
    with log.open("ab") as out:
        proc = subprocess.Popen([sys.executable, "-m", "cfframe.cli", *argv],
                                stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env=env, cwd=str(run_dir.parent),
                                preexec_fn=_pdeathsig if sys.platform == "linux" else None)
        record["pid"] = proc.pid
        write_record(record_path, record)
        reason = None
        while True:
            try:
                code = proc.wait(timeout=_POLL)
                break
            except subprocess.TimeoutExpired:
                pass
            rss = _rss(proc.pid)
            peak = max(peak, rss)
            if timeout and time.monotonic() - t0 > timeout:
                reason = "timeout"
            elif mem_limit and rss > mem_limit:
                reason = "memory"
            if reason:
                _stop(proc)
                code = proc.returncode
                break
    record["wall_time"] = time.monotonic() - t0
    record["peak_memory_mb"] = peak / 2**20 if peak else None
    record["exit_code"] = code
    record["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    if reason == "timeout":
        record["error"] = f"over its time limit: stopped after {timeout:g} s"
    elif reason == "memory":
        record["error"] = (f"over its memory limit: {peak / 2**20:.0f} MB resident, limit "
                           f"{mem_limit / 2**20:.0f} MB")
    elif code < 0:
        reason = "signal"
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = str(-code)
        record["error"] = f"killed by signal {name}"
    elif code in (130, 143):  # cfframe's own exit on SIGINT / SIGTERM: checkpoint written
        reason = "interrupted"
        record["error"] = f"interrupted (exit {code}): {_error_line(log, offset, code)}"
    elif code != 0:
        reason = "exit"
        record["error"] = f"exit {code}: {_error_line(log, offset, code)}"
    record["status"] = "done" if reason is None else "failed"
    record["reason"] = reason
    write_record(record_path, record)
    return record
