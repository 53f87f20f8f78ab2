"""Running a sweep on Dask: plan (what is finished, what resumes), submit, watch, collect.

The output directory of a sweep::

    OUT/sweep.toml          the sweep file, as read
    OUT/sweep.json          what happened: every task's parameters, status, error, wall time
    OUT/tasks/<id>/         the task's run directory (what ``cfframe run`` writes)
    OUT/tasks/<id>.json     the task's record: command, status, reason, exit code, error
    OUT/tasks/<id>.log      the command's output, every attempt
    OUT/results.nc          the Dataset (NetCDF-4/HDF5, h5netcdf): one dim per swept key
    OUT/results.csv         one line per task (configurations.csv: per QE configuration)
    OUT/figures/*.png       every collected quantity against every swept parameter

A task is finished when its record says ``done`` with the task's own parameters and its
run directory is complete (for a scene: ``timeseries.h5``, ``analysis.json`` if the scene
has an analysis, and a ``scene.toml`` equal to the task's resolved scene).  ``--resume``
skips finished tasks, resumes a run that was stopped from outside (the sweep killed, a
time or memory limit, a dead worker) from its ``checkpoint.h5`` and starts any other
(a failed run, a damaged directory) afresh.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import sys
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import EXIT_TASKS_FAILED, RunDirectoryError, SceneError
from ..io.lock import LOCK_NAME, RunLock
from .spec import SweepSpec, Task, load_sweep, parse_memory, qe_argv
from .tasks import (
    KILLED_REASONS,
    THREAD_VARIABLES,
    read_record,
    run_task,
    write_record,
    write_text_atomic,
)

__all__ = ["run_sweep", "SweepResult", "plan", "default_out_dir", "SWEEPS_DIR",
           "EXIT_TASKS_FAILED"]

SWEEPS_DIR = Path("runs")
#: what a sweep writes at the top of its output directory (removed by ``--overwrite``)
_OWN = ("sweep.toml", "sweep.json", "tasks", "results.nc", "results.csv",
        "configurations.csv", "figures")


@dataclass
class SweepResult:
    """The outcome of :func:`run_sweep`."""

    out: Path
    spec: SweepSpec
    records: dict[str, dict[str, Any]]   # task id -> its record
    skipped: list[str]                   # finished before this call
    ran: list[str]                       # run in this call
    failed: list[str]                    # failed (in this call)
    dataset: Any = None                  # xarray.Dataset
    paths: dict[str, Path] = field(default_factory=dict)
    figures: list[Path] = field(default_factory=list)
    wall_time: float = 0.0
    dashboard: str | None = None
    scheduler: str = ""
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.failed

    @property
    def exit_code(self) -> int:
        return 0 if self.ok else EXIT_TASKS_FAILED

    def task(self, task_id: str) -> Task:
        return next(t for t in self.spec.tasks if t.id == task_id)


def default_out_dir(spec: SweepSpec) -> Path:
    return SWEEPS_DIR / f"sweep-{spec.name}"


# ----------------------------------------------------------------------------------------
# the plan
# ----------------------------------------------------------------------------------------
def _same_params(rec: dict[str, Any], task: Task) -> bool:
    return json.dumps(rec.get("params"), sort_keys=True, default=str) == \
        json.dumps(task.params, sort_keys=True, default=str)


def _complete(spec: SweepSpec, task: Task, run_dir: Path) -> str:
    """'' if the run directory is a finished run of this task, else what is missing."""
    if spec.kind == "qe-sequence":
        for name in ("sequence.csv", "sequence.json"):
            if not (run_dir / name).is_file():
                return f"no {name}"
        return ""
    import tomllib

    for name in ("scene.toml", "timeseries.h5"):
        if not (run_dir / name).is_file():
            return f"no {name}"
    try:
        recorded = (run_dir / "scene.toml").read_text().strip()
    except OSError as exc:
        return f"scene.toml unreadable ({exc})"
    if recorded != task.expected_scene.strip():
        return "its scene.toml is not the task's scene"
    if "analysis" in tomllib.loads(task.expected_scene) and \
            not (run_dir / "analysis.json").is_file():
        return "no analysis.json"
    return ""


def plan(spec: SweepSpec, out: Path) -> tuple[list[Task], list[tuple[Task, str, int]],
                                              list[str]]:
    """(finished tasks, [(task, mode, attempt)] to run, notes).  ``mode``: ``fresh``,
    ``resume`` (from the run's checkpoint) or ``overwrite``."""
    done: list[Task] = []
    todo: list[tuple[Task, str, int]] = []
    notes: list[str] = []
    tasks_dir = out / "tasks"
    for task in spec.tasks:
        run_dir = tasks_dir / task.id
        rec = read_record(tasks_dir / f"{task.id}.json")
        attempt = int(rec.get("attempt", 0)) + 1 if rec else 1
        if rec and rec.get("status") == "done" and rec.get("exit_code") == 0 \
                and _same_params(rec, task):
            missing = _complete(spec, task, run_dir)
            if not missing:
                done.append(task)
                continue
            notes.append(f"task {task.id}: recorded as done but {missing}; run again")
            todo.append((task, "overwrite", attempt))
            continue
        occupied = run_dir.is_dir() and any(p.name != LOCK_NAME for p in run_dir.iterdir())
        if not occupied:
            todo.append((task, "fresh", attempt))
            continue
        stopped = rec is None or rec.get("status") == "running" or \
            rec.get("reason") in KILLED_REASONS
        if spec.kind == "scene" and stopped and (run_dir / "checkpoint.h5").is_file():
            todo.append((task, "resume", attempt))
        else:
            todo.append((task, "overwrite", attempt))
    return done, todo, notes


def _command(spec: SweepSpec, task: Task, run_dir: Path) -> tuple[list[str], str]:
    """The task's ``cfframe`` arguments and the equivalent shell command."""
    import shlex

    if spec.kind == "scene":
        argv = ["run", spec.base, "--preset", spec.options.preset]
        for o in task.overrides:
            argv += ["--set", o]
    else:
        argv = ["qe-sequence", *qe_argv(task.values)]
    argv += ["--out", str(run_dir), "--quiet"]
    return argv, "cfframe " + " ".join(shlex.quote(a) for a in argv)


# ----------------------------------------------------------------------------------------
# the output directory
# ----------------------------------------------------------------------------------------
def _prepare_out(out: Path, resume: bool, overwrite: bool) -> None:
    """Refuse (exit 2) what cannot be used; nothing is written here."""
    if resume and overwrite:
        raise SceneError("--resume and --overwrite: choose one (continue the sweep, or "
                         "replace it)")
    if not str(out).strip():
        raise RunDirectoryError("--out '': the output directory name is empty")
    if out.exists() and not out.is_dir():
        raise RunDirectoryError(f"output directory {str(out)!r} is a file, not a directory")
    if not out.is_dir():
        return
    content = [p for p in out.iterdir() if p.name != LOCK_NAME]
    if not content:
        return
    if not (out / "sweep.toml").is_file():
        raise RunDirectoryError(f"output directory {str(out)!r} is not empty and holds no "
                                "sweep (no sweep.toml); give another --out")
    if not (resume or overwrite):
        raise RunDirectoryError(f"output directory {str(out)!r} holds a sweep (use --resume "
                                "to continue it, --overwrite to replace it, or another --out)")


def _clear(out: Path) -> None:
    for name in _OWN:
        p = out / name
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        elif p.exists() or p.is_symlink():
            p.unlink()


# ----------------------------------------------------------------------------------------
# Dask
# ----------------------------------------------------------------------------------------
def _dask():
    try:
        import dask  # noqa: F401
        import distributed  # noqa: F401
    except ImportError:
        raise SceneError("cfframe sweep runs on Dask, which is not installed: "
                         "pip install 'cfframe[sweep]'") from None


def _bokeh() -> bool:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True


def _start(scheduler: str | None, workers: int, memory: int | None, threads: int):
    """(client, cluster or None, description)."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler)  # distributed.comm.timeouts.connect (30 s)
        except (OSError, TimeoutError, ValueError) as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise SceneError(f"--scheduler {scheduler!r}: cannot connect to a Dask scheduler "
                             f"there ({msg})") from None
        return client, None, f"scheduler {scheduler}"
    n = workers or os.cpu_count() or 1
    env = {v: str(threads) for v in THREAD_VARIABLES}
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               memory_limit="auto" if memory is None else memory,
                               dashboard_address=":8787" if _bokeh() else None,
                               silence_logs=logging.ERROR, env=env)
    client = Client(cluster)
    info = client.scheduler_info().get("workers", {})
    limit = next(iter(info.values()), {}).get("memory_limit") if info else None
    mem = f", {limit / 2**30:.1f} GiB each" if limit else ", no memory limit"
    return client, cluster, (f"LocalCluster: {n} worker process{'es' if n > 1 else ''}, "
                             f"1 thread each{mem}")


def _dashboard(client) -> str | None:
    try:
        services = client.scheduler_info().get("services", {})
    except Exception:  # noqa: BLE001 - informative only
        return None
    return client.dashboard_link if "dashboard" in services else None


# ----------------------------------------------------------------------------------------
def run_sweep(sweep: str | os.PathLike | SweepSpec, out: str | os.PathLike | None = None, *,
              scheduler: str | None = None, workers: int | None = None,
              resume: bool = False, overwrite: bool = False, quiet: bool = True,
              figures: bool = True, timeout: float | None = None,
              message: Callable[[str], None] | None = None) -> SweepResult:
    """Run a sweep (a sweep file's path or a :class:`SweepSpec`) on Dask.

    ``scheduler``: the address of a running Dask scheduler (default: a ``LocalCluster`` of
    ``workers`` processes, one per core unless the sweep says otherwise, one thread each);
    ``resume``: continue the sweep in ``out`` (finished tasks are not rerun); ``overwrite``:
    replace it; ``timeout``: seconds per task (overrides the sweep's); ``message``: gets
    one-line notes (dashboard address, plan, failures); ``quiet``: no progress bar.

    Raises :class:`~cfframe.errors.SceneError` for bad input (nothing written).  A failing
    task does not raise: it is in ``result.failed`` with its record.
    """
    say = message or (lambda s: None)
    t_start = time.monotonic()
    spec = sweep if isinstance(sweep, SweepSpec) else load_sweep(sweep)
    out = Path(out) if out is not None else default_out_dir(spec)
    if workers is not None and workers < 0:
        raise SceneError(f"--workers {workers}: must be >= 0 (0: one per core)")
    if timeout is not None and not timeout >= 0:
        raise SceneError(f"--timeout {timeout!r}: must be >= 0 seconds (0: no limit)")
    _prepare_out(out, resume, overwrite)
    _dask()
    memory = parse_memory(spec.options.memory_limit, "[sweep] memory_limit")
    task_timeout = spec.options.timeout if timeout is None else float(timeout)
    n_workers = workers if workers is not None else spec.options.workers
    # what is left to do, read before anything is written (a scheduler that cannot be
    # reached is bad input: nothing written)
    todo = spec.tasks if overwrite else plan(spec, out)[1]
    # Dask's own INFO lines (scheduler and cluster start-up) only when asked for (-v)
    dask_log = logging.getLogger("distributed")
    old_level = dask_log.level
    if logging.getLogger().getEffectiveLevel() > logging.INFO:
        dask_log.setLevel(logging.WARNING)
    client = cluster = None
    lock = RunLock(out)
    try:
        where, dashboard = scheduler or "", None
        if todo:
            client, cluster, where = _start(scheduler, n_workers, memory,
                                            spec.options.threads)
            dashboard = _dashboard(client)
        out.mkdir(parents=True, exist_ok=True)
        lock.acquire()
        if overwrite:
            _clear(out)
        write_text_atomic(out / "sweep.toml", spec.text)
        tasks_dir = out / "tasks"
        tasks_dir.mkdir(exist_ok=True)
        done, todo, notes = plan(spec, out)  # again, under the lock
        for n in notes:
            say(n)
        resumed = sum(1 for _, m, _ in todo if m == "resume")
        say(f"sweep {spec.name}: {len(spec.tasks)} tasks: {len(done)} finished before, "
            f"{len(todo)} to run" + (f" ({resumed} resumed from their checkpoints)"
                                     if resumed else ""))
        records: dict[str, dict[str, Any]] = {}
        for t in done:
            records[t.id] = read_record(tasks_dir / f"{t.id}.json") or {}
        ran: list[str] = []
        failed: list[str] = []
        if todo:
            say(f"dask: {where}; dashboard: "
                + (dashboard or "not available (install bokeh>=3.1 to have one)"))
            _submit_and_wait(client, spec, out, todo, records, ran, failed, memory,
                             task_timeout, quiet, say)
        result = SweepResult(out=out, spec=spec, records=records,
                             skipped=[t.id for t in done], ran=ran, failed=failed,
                             dashboard=dashboard, scheduler=where)
        _finish(result, figures, t_start)
        return result
    finally:
        lock.release()
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        dask_log.setLevel(old_level)


def _payload(spec, out, task, mode, attempt, memory, timeout) -> dict[str, Any]:
    run_dir = out.resolve() / "tasks" / task.id
    argv, command = _command(spec, task, run_dir)
    return {"id": task.id, "params": task.params, "argv": argv, "command": command,
            "mode": mode, "attempt": attempt, "run_dir": str(run_dir),
            "record": str(run_dir.parent / f"{task.id}.json"),
            "log": str(run_dir.parent / f"{task.id}.log"), "threads": spec.options.threads,
            "timeout": timeout, "memory_limit": memory}


def _submit_and_wait(client, spec, out, todo, records, ran, failed, memory, timeout, quiet,
                     say) -> None:
    from distributed import as_completed

    futures = {}
    payloads = {}
    for task, mode, attempt in todo:
        p = _payload(spec, out, task, mode, attempt, memory, timeout)
        payloads[task.id] = p
        fut = client.submit(run_task, p, key=f"cfframe-sweep-{task.id}-"
                            f"{uuid.uuid4().hex[:8]}", pure=False)
        futures[fut] = task
    bar = None
    if not quiet:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(futures), file=sys.stderr, unit="task", dynamic_ncols=True,
                   desc=f"sweep {spec.name}")
    try:
        for fut in as_completed(futures):
            task = futures[fut]
            try:
                rec = fut.result()
            except Exception as exc:  # noqa: BLE001 - a dead worker or a lost scheduler
                rec = _lost(payloads[task.id], exc)
            records[task.id] = rec
            ran.append(task.id)
            if rec.get("status") != "done":
                failed.append(task.id)
                say(f"task {task.id} failed: {rec.get('error')}")
            if bar is not None:
                bar.set_postfix_str(f"failed={len(failed)}", refresh=False)
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()


def _lost(payload: dict[str, Any], exc: BaseException) -> dict[str, Any]:
    """The record of a task whose worker died (or whose result was lost)."""
    prev = read_record(payload["record"]) or {}
    name = type(exc).__name__
    text = str(exc).splitlines()[0] if str(exc) else ""
    reason = "worker" if name in ("KilledWorker", "CancelledError", "CommClosedError",
                                  "FutureCancelledError") else "error"
    rec = {**prev, "id": payload["id"], "params": payload["params"],
           "command": payload["command"], "attempt": payload["attempt"],
           "mode": payload["mode"], "status": "failed", "reason": reason,
           "error": (f"the worker running it died ({name}: {text})" if reason == "worker"
                     else f"{name}: {text}")[:500]}
    write_record(payload["record"], rec)
    return rec


def _finish(result: SweepResult, figures: bool, t_start: float) -> None:
    from .results import META_COLUMNS, build_dataset, collect_row, write_figures, write_results

    spec, out = result.spec, result.out
    rows: dict[str, dict[str, Any]] = {}
    arrays: dict[str, dict[str, list[float]]] = {}
    for t in spec.tasks:
        rec = result.records.get(t.id)
        if rec is None:
            continue
        row = {k: rec.get(k) for k in META_COLUMNS if k != "task"}
        row = {"task": t.id, **row}
        if rec.get("status") == "done":
            scalars, arr, warns = collect_row(spec, out / "tasks" / t.id)
            row.update(scalars)
            arrays[t.id] = arr
            result.warnings.extend(f"task {t.id}: {w}" for w in warns)
        rows[t.id] = row
    result.dataset = build_dataset(spec, rows, arrays)
    result.paths = write_results(spec, out, rows, arrays, result.dataset)
    if figures:
        result.figures = write_figures(spec, result.dataset, out)
    result.wall_time = time.monotonic() - t_start
    summary = {
        "name": spec.name, "kind": spec.kind, "base": spec.base,
        "dims": {d.name: list(d.keys) for d in spec.dims}, "tasks": len(spec.tasks),
        "finished_before": len(result.skipped), "ran": len(result.ran),
        "failed": [{"id": i, "params": result.records[i].get("params"),
                    "reason": result.records[i].get("reason"),
                    "exit_code": result.records[i].get("exit_code"),
                    "error": result.records[i].get("error")} for i in result.failed],
        "scheduler": result.scheduler, "dashboard": result.dashboard,
        "wall_time": result.wall_time,
        "task_wall_time_total": sum(float(r.get("wall_time") or 0.0)
                                    for r in result.records.values()),
        "results": {k: str(v) for k, v in result.paths.items()},
        "figures": [str(p) for p in result.figures], "warnings": result.warnings,
    }
    try:  # every invocation of the sweep (the first one's wall time survives a resume)
        history = json.loads((out / "sweep.json").read_text()).get("invocations", [])
    except (OSError, ValueError, AttributeError):
        history = []
    summary["invocations"] = [*history, {
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "wall_time": result.wall_time,
        "ran": len(result.ran), "failed": len(result.failed),
        "scheduler": result.scheduler}]
    write_text_atomic(out / "sweep.json", json.dumps(summary, indent=2, default=str) + "\n")
