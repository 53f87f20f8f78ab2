"""The time step (paper Sec. III A), the run loop, checkpoints and resume.

One step from (x^n, u~^{n-1/2}) and the last step's acceleration a^{n-1}
(:class:`cfframe.stepping.Leapfrog`, second order):

1. ``hydro.prepare``: neighbours, rho_* at x^n; u~^n predicted = u~^{n-1/2} + dt_{n-1}/2 a^{n-1};
2. the layout (:mod:`cfframe.layout`): centres, radii, symmetry;
3. sample the matter at the solver's nodes and solve the CF equations (warm start);
4. the metric at the particles; accelerations a^n (Eq. 39, + back-reaction) at
   (x^n, u~^n); u~^n corrected with a^n and v^n (Eq. 40); diagnostics at t^n;
   kick u~^{n+1/2} = u~^{n-1/2} + (dt_{n-1} + dt_n)/2 a^n (the first step's kick is the
   half step of the leapfrog start);
5. predict x^{n+1/2} = x^n + dt_n/2 v^n, prepare there, re-solve at (x^{n+1/2}, u~^{n+1/2});
   v^{n+1/2} (Eq. 40) there; drift x^{n+1} = x^n + dt_n v^{n+1/2};
6. output on cadence; checkpoint on cadence.

A run stops at the first t^n >= t_end (the last state is observed, not advanced), so a run
to T/2 resumed to T reproduces a run to T bit for bit (same thread counts).
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno as errno_mod
import functools
import importlib.metadata as md
import json
import math
import os
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import registry
from .diagnostics import core_diagnostics
from .errors import (
    CFFrameError,
    CheckpointError,
    FieldSolveError,
    Interrupted,
    NonFiniteError,
    OutputWriteError,
    ParticleError,
    PluginOutputError,
    RunDirectoryError,
    SceneError,
)
from .interfaces import (
    EOSState,
    EquationOfState,
    MatterSample,
    Metric,
    MetricAtPoints,
    ParticleState,
)
from .io.atomic import (
    atomic_write_text,
    disk_errno,
    is_temporary,
    output_write_error,
    remove_stale_temporaries,
)
from .io.checkpoint import read_checkpoint, write_checkpoint
from .io.lock import LOCK_NAME, RunLock
from .io.snapshots import snapshot_name, write_snapshot
from .io.timeseries import TimeSeries
from .layout import (
    compute_layout,
    layout_changed,
    layout_from_tree,
    layout_geometry,
    layout_row,
    layout_to_tree,
)
from .numerics.threads import blas_threads, numba_threads
from .options import options_to_dict
from .quadrupole import omega_estimator_of
from .records import Layout, ParticleQuantities, Symmetry
from .scene import RESUME_SAFE_RUN_KEYS, RunOptions, Scene
from .stepping import Leapfrog
from .units import Units
from .version import __version__

__all__ = ["Run", "StepInfo", "run", "default_out_dir", "resolve_out_dir", "RUNS_DIR"]

#: where runs go without ``--out``: ``runs/SCENE-PRESET`` below the working directory
RUNS_DIR = Path("runs")

_EPS = 1e-12


@dataclass
class StepInfo:
    """What a step produced; passed to the ``cfframe_step_end`` and diagnostics hooks.

    ``t`` and ``row`` refer to the observed state x^n; ``dt`` is the step taken from it
    (0 for the final observation).
    """

    step: int
    t: float
    dt: float
    row: dict[str, Any]
    output: bool
    final: bool
    metric: Metric
    metric_at: MetricAtPoints
    velocities: np.ndarray
    u_tilde: np.ndarray            # synchronised to t
    lorentz_factor: np.ndarray     # synchronised to t
    state: ParticleState | None = None           # the observed particles (u~ synchronised)
    quantities: dict[str, np.ndarray] | None = None  # particle quantities at t
    layout: Layout | None = None                 # the layout the observed solve ran on


def _initial_layout(init, symmetry, options) -> Layout | None:
    """The binary layout of initial data that label their two stars (``init.bodies``)."""
    if init.bodies is None:
        return None
    from .layout import binary_layout

    st = init.state
    labels = np.asarray(init.bodies)
    if labels.shape != (st.n,) or not np.all((labels == 0) | (labels == 1)) \
            or labels.min() == labels.max():
        raise SceneError(f"[initial_data] bodies: expected a label 0 or 1 for each of the "
                         f"{st.n} particles, both present (got shape {labels.shape})")
    return binary_layout(st.positions, st.masses, st.smoothing_length, None, labels == 1,
                         symmetry=symmetry, options=options)


def _metric_at_to_tree(m: MetricAtPoints) -> dict[str, np.ndarray]:
    return {f.name: np.asarray(getattr(m, f.name)) for f in dataclasses.fields(m)}


def _metric_at_from_tree(tree: dict[str, np.ndarray]) -> MetricAtPoints:
    return MetricAtPoints(**{f.name: np.asarray(tree[f.name])
                             for f in dataclasses.fields(MetricAtPoints)})


@functools.cache
def _library_versions() -> tuple[tuple[str, str], ...]:
    out = []
    for dist in ("numpy", "scipy", "numba", "h5py", "pluggy", "pyamg", "scikit-fem"):
        with contextlib.suppress(md.PackageNotFoundError):
            out.append((dist, md.version(dist)))
    return tuple(out)


def _versions(components: dict[str, Any]) -> dict[str, str]:
    out = {"cfframe": __version__, **dict(_library_versions())}
    for info in registry.plugin_info():
        key = f"{info.kind}:{info.name}"
        if any(c.get("kind") == info.kind and c.get("name") == info.name
               for c in components.values()):
            out[key] = f"{info.distribution} {info.version}"
    return out


# ----------------------------------------------------------------------------------------
# the plugin seams: what a plugin returns is checked where it enters the core
# ----------------------------------------------------------------------------------------
def plugin_label(kind: str, component) -> str:
    """``eos 'polytrope' (cfframe_eos.polytrope.Polytrope)``: the seam, entry-point name and
    class of a component, for messages."""
    cls = type(component)
    name = getattr(component, "entry_point_name", None) or cls.__name__
    return f"{kind} {name!r} ({cls.__module__}.{cls.__qualname__})"


def _first_bad_row(arr: np.ndarray) -> tuple[int, int, int]:
    """(first row, rows affected, rows) of an array with non-finite entries."""
    rows = arr.reshape(len(arr), -1) if arr.ndim else arr.reshape(1, 1)
    bad = np.flatnonzero(~np.isfinite(rows).all(1))
    return int(bad[0]), len(bad), len(rows)


def check_plugin_output(label: str, quantity: str, arr, ids=None, what: str = "particle"
                        ) -> None:
    """Raise :class:`~cfframe.errors.PluginOutputError` naming the plugin and the quantity
    if ``arr`` holds a NaN or an infinity (a cheap vectorised check)."""
    a = np.asarray(arr)
    if a.size == 0 or (a.dtype.kind in "fc" and np.isfinite(a).all()) or a.dtype.kind in "iub":
        return
    i, k, n = _first_bad_row(a)
    if ids is not None and i < len(ids):
        where = f"{what} id {int(ids[i])}"
    else:
        where = f"{what} {i}"
    value = a.reshape(len(a), -1)[i] if a.ndim else a
    shown = np.array2string(np.asarray(value).ravel()[:3], precision=4, separator=", ")
    raise PluginOutputError(f"{label} returned a non-finite {quantity} of {where} "
                            f"({shown}; {k} of {n} {what}s affected)",
                            plugin=label, quantity=quantity, index=i)


class CheckedEOS(EquationOfState):
    """The EOS plugin as the hydro, the field solver and the core see it during a run: every
    :class:`~cfframe.interfaces.EOSState` it returns is checked to be finite, and a NaN or
    an infinity is reported naming the EOS, the quantity and the density and entropy it was
    asked at (:class:`~cfframe.errors.PluginOutputError`, exit code 4).  Everything else is
    the wrapped EOS's own (attributes are read through)."""

    def __init__(self, inner: EquationOfState):  # noqa: D107 - no Component.__init__
        self._inner = inner
        self.options = inner.options
        self.entry_point_name = getattr(inner, "entry_point_name", None)
        self.scale_free = getattr(inner, "scale_free", False)
        self.label = plugin_label("eos", inner)

    def __getattr__(self, name):
        if name == "_inner":  # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self._inner, name)

    @property
    def wrapped(self) -> EquationOfState:
        return self._inner

    def _checked(self, st, rho, s, method: str):
        for f in ("pressure", "eps", "enthalpy", "cs2"):
            v = np.asarray(getattr(st, f, 0.0))
            if v.size and v.dtype.kind in "fc" and not np.isfinite(v).all():
                bad = ~np.isfinite(v)
                flat = np.flatnonzero(bad.ravel())
                i = int(flat[0])
                r = float(np.broadcast_to(np.asarray(rho, dtype=float), v.shape).ravel()[i])
                e = float(np.broadcast_to(np.asarray(s, dtype=float), v.shape).ravel()[i]
                          if s is not None else self._inner.reference_entropy)
                raise PluginOutputError(
                    f"{self.label} returned a non-finite {f} ({float(v.ravel()[i])!r}) from "
                    f"{method}(rho = {r:.6g}, s = {e:.6g}) ({len(flat)} of {v.size} points "
                    "affected)", plugin=self.label, quantity=f, index=i)
        return st

    def evaluate(self, rho, s) -> EOSState:
        return self._checked(self._inner.evaluate(rho, s), rho, s, "evaluate")

    def cold(self, rho) -> EOSState:
        return self._checked(self._inner.cold(rho), rho, None, "cold")

    @property
    def reference_entropy(self) -> float:
        return self._inner.reference_entropy

    def entropy_from_pressure(self, rho, pressure):
        return self._inner.entropy_from_pressure(rho, pressure)

    def density_from_pressure(self, pressure, s):
        return self._inner.density_from_pressure(pressure, s)

    def density_from_enthalpy(self, h, s):
        return self._inner.density_from_enthalpy(h, s)

    def scaled(self, length_factor: float) -> EquationOfState:
        return CheckedEOS(self._inner.scaled(length_factor))

    def provenance(self) -> dict[str, Any]:
        return self._inner.provenance()


def _checked_sampler(sample, label: str):
    """The hydro's matter sampler as the field solver gets it: each
    :class:`~cfframe.interfaces.MatterSample` is checked to be finite."""

    def checked(points, weights=None):
        smp = sample(points, weights) if weights is not None else sample(points)
        if isinstance(smp, MatterSample):
            for f in ("rho_star", "entropy", "u_tilde"):
                v = np.asarray(getattr(smp, f))
                if f == "entropy":  # any value where rho_* = 0
                    rho = np.asarray(smp.rho_star)
                    if v.shape == rho.shape:
                        v = np.where(rho > 0, v, 0.0)
                check_plugin_output(label, f"matter sample {f}", v, what="point")
        return smp

    return checked


#: what a builder or the first solve raises for a value it cannot take (not a
#: CFFrameError: those carry their own exit code)
_VALUE_ERRORS = (ValueError, ArithmeticError, np.linalg.LinAlgError)


# ----------------------------------------------------------------------------------------
# SIGINT / SIGTERM: a checkpoint at the next step boundary, then exit 130 / 143
# ----------------------------------------------------------------------------------------
_STOP_SIGNALS = tuple(s for s in (getattr(signal, "SIGINT", None),
                                  getattr(signal, "SIGTERM", None)) if s is not None)


def _isatty(fd: int) -> bool:
    try:
        return os.isatty(fd)
    except OSError:
        return False


def _signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class _StopSignals:
    """SIGINT and SIGTERM during a run.  While ``deferred`` (the steps), the first signal
    is only recorded: the loop writes a checkpoint at the end of the step and raises
    :class:`~cfframe.errors.Interrupted`; a second one, or any signal outside the steps
    (the set-up, the analysis), raises it at once.  Installed only in the main thread, and
    not for a signal the process ignores (``nohup``, a background job); the previous
    handlers come back at the end."""

    #: what an immediate stop says, by the phase the run is in
    _AT_ONCE = {
        "setup": "stopped during the set-up; nothing to resume: run it again",
        "steps": "stopped at once (a second signal), without a checkpoint of this step; "
                 "--resume continues from the last checkpoint",
        "finish": "stopped in the analysis after the last step; --resume repeats the last "
                  "step's output and the analysis",
    }

    def __init__(self):
        self.previous: dict[int, Any] = {}
        self.deferred = False
        self.received: int | None = None
        self.phase = "setup"

    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self
        for s in _STOP_SIGNALS:
            try:
                if signal.getsignal(s) is signal.SIG_IGN:
                    continue
                self.previous[s] = signal.signal(s, self._handle)
            except (ValueError, OSError, TypeError):  # pragma: no cover - embedded
                pass
        return self

    def __exit__(self, *exc):
        for s, h in self.previous.items():
            with contextlib.suppress(ValueError, OSError, TypeError):
                signal.signal(s, h if h is not None else signal.SIG_DFL)
        self.previous.clear()

    def _handle(self, signum, frame):
        name = _signal_name(signum)
        if self.deferred and self.received is None:
            self.received = signum
            lead = "\n" if _isatty(2) else ""  # off a progress bar's line
            with contextlib.suppress(OSError):  # os.write: no buffered stream re-entered
                os.write(2, f"{lead}cfframe: {name} received: stopping at the end of this "
                            "step with a checkpoint (send it again to stop at once)\n"
                         .encode())
            return
        raise Interrupted(f"{name}: {self._AT_ONCE.get(self.phase, 'stopped at once')}",
                          signum)


class Run:
    """One evolution of a scene into an output directory.

    Parameters
    ----------
    scene : a validated :class:`~cfframe.scene.Scene`
    out : output directory (created; must be empty unless ``resume`` or ``overwrite``)
    resume : continue from ``out/checkpoint.h5``
    quiet : no progress bar
    """

    def __init__(self, scene: Scene, out: str | Path, *, resume: bool = False,
                 quiet: bool = False, overwrite: bool = False, plugin_manager=None):
        self.scene = scene
        self.out_dir = Path(out)
        self.resume = resume
        self.quiet = quiet
        self.overwrite = overwrite
        self.pm = plugin_manager or registry.plugin_manager()
        self.units = Units(scene.run.mass_unit_msun)
        self.symmetry = Symmetry.of(scene.run.symmetry)
        self.timeseries = TimeSeries()
        self.layout = None  # the last step's layout (checkpointed)
        self.status: int | None = None
        self.message: str = ""
        self.headline: dict[str, Any] = {}
        self.t = 0.0
        self.step = 0
        self.dt_prev = 0.0
        self.integrator: Leapfrog | None = None
        self.metric: Metric | None = None
        self.metric_at_prev: MetricAtPoints | None = None
        self.next_output_time = 0.0
        self.snapshot_index = 0
        self.last_snapshot_step = -1
        self.initial_info: dict[str, Any] = {}
        self.warnings: list[str] = []
        self.field_iterations_step = 0
        self.field_wall_step = 0.0
        self.last_step: StepInfo | None = None
        self.started_wall = time.perf_counter()
        self.lock = RunLock(self.out_dir)
        self.last_checkpoint_step: int | None = None
        self.last_checkpoint_t = 0.0
        self._wrote_timeseries = False
        self._wrote_scene = False
        self._created_dirs: list[Path] = []
        self._labels: dict[str, str] = {}
        self._stop = _StopSignals()

    # ---------------------------------------------------------------- setup
    @property
    def output_every(self) -> float:
        r = self.scene.run
        return r.output_every if r.output_every > 0 else (r.t_end / 10 if r.t_end > 0 else 1.0)

    def provenance(self) -> dict[str, Any]:
        comps = {}
        for kind, spec in self.scene.components().items():
            comp = getattr(self, {"field_solver": "solver"}.get(kind, kind), None)
            opts = comp.options if comp is not None else spec.options
            comps[kind] = {"kind": spec.kind, "name": spec.name, "options": options_to_dict(opts)}
        return {
            "scene_toml": self.scene.text,
            "scene_resolved_toml": self.scene.resolved_toml(),
            "scene_source": self.scene.source,
            "preset": self.scene.preset,
            "overrides": list(self.scene.overrides),
            "components": comps,
            "versions": _versions(comps),
            "units": self.units.as_attrs(),
            "initial_data": {"kind": self.scene.initial_data.kind,
                             "options": options_to_dict(self.scene.initial_data.options),
                             "info": self.initial_info},
        }

    def _make_components(self):
        sc = self.scene
        self.eos = sc.eos.create()
        self.hydro = sc.hydro.create()
        self.solver = sc.field_solver.create()
        self.backreaction = sc.backreaction.create()
        self.analysis = None
        if sc.analysis is not None:
            from .analyses import get_analysis

            self.analysis = get_analysis(sc.analysis.kind)(sc.analysis.options)
        self._labels = {"hydro": plugin_label("hydro", self.hydro),
                        "field_solver": plugin_label("field_solver", self.solver),
                        "backreaction": plugin_label("backreaction", self.backreaction)}

    @property
    def seam_eos(self) -> CheckedEOS:
        """The EOS as the hydro, the field solver and the diagnostics get it: its states
        are checked to be finite (:class:`CheckedEOS`); ``self.eos`` is the plugin itself."""
        if getattr(self, "_seam_eos", None) is None or self._seam_eos.wrapped is not self.eos:
            self._seam_eos = CheckedEOS(self.eos)
        return self._seam_eos

    def setup(self) -> None:
        """Build the components and the initial state (or load the checkpoint).

        The output directory is created and locked before the expensive set-up (an
        unusable directory is refused at once); a fresh run whose set-up fails leaves
        nothing behind (:meth:`close`)."""
        self._check_out_path()
        self._make_components()
        ckpt = self.out_dir / "checkpoint.h5"
        if self.resume:
            if not ckpt.is_file():
                raise SceneError(f"--resume: no checkpoint at {ckpt}")
            self.lock.acquire()
            self._clean_stale_temporaries()
            self._load_checkpoint(ckpt)
            return
        if self.out_dir.is_dir():
            self.lock.acquire()  # before the emptiness check: a running run is named
        self._check_empty()
        self._make_out_dir()
        if not self.lock.held:
            self.lock.acquire()
        self._check_empty()  # another run may have filled it since the first check
        self._clean_stale_temporaries()
        # bad input must be found before anything is written
        try:
            init, initial_layout = self._initial_data()
        except CFFrameError:
            raise
        except (*_VALUE_ERRORS, RuntimeError) as exc:  # RuntimeError: did not converge
            raise self._bad_values(f"[initial_data] kind = {self.scene.initial_data.kind!r}: "
                                   "the initial data cannot be built", exc) from exc
        self._check_empty()
        if self.overwrite:
            self._remove_previous_run()
        atomic_write_text(self.out_dir / "scene.toml", self.scene.resolved_toml() + "\n",
                          "the resolved scene")
        self._wrote_scene = True
        self.hydro.initialize(init.state, self.seam_eos, self.symmetry)
        self.integrator = Leapfrog(self.hydro)
        n = len(self.hydro.positions)
        if init.metric is not None:
            self.metric_at_prev = init.metric(np.array(self.hydro.positions))
            self._initial_metric_given = True
        else:
            self.metric_at_prev = MetricAtPoints.flat(n)
            self._initial_metric_given = False
        self.t = 0.0
        self.step = 0
        self.dt_prev = 0.0
        self.next_output_time = 0.0
        # the initial data's two stars, if it labels them; the first step's membership
        # follows from their frame
        self.layout = initial_layout

    def _initial_data(self):
        """Build the initial data and check them (finite, symmetric, a layout the solver
        takes): ``(init, initial layout)``."""
        from .fields.solver import check_layout
        from .initial_data.registry import SceneComponents, get
        from .initial_data.symmetry import check_symmetry
        from .layout import particle_layout

        builder = get(self.scene.initial_data.kind)
        init = builder.build(self.scene.initial_data.options, SceneComponents(
            eos=self.eos, hydro=self.hydro, symmetry=self.symmetry,
            field_solver=self.solver, backreaction=self.backreaction))
        if init.eos is not None:
            self.eos = init.eos
        self.initial_info = dict(init.info)
        _validate_initial(init.state)
        check_symmetry(init.state, self.symmetry, init.metric)
        st0 = init.state
        initial_layout = _initial_layout(init, self.symmetry, self.scene.layout)
        check_layout(self.solver, initial_layout or particle_layout(
            st0.positions, st0.masses, st0.smoothing_length, symmetry=self.symmetry,
            ids=st0.ids, options=self.scene.layout))
        return init, initial_layout

    def _bad_values(self, what: str, exc: BaseException) -> SceneError:
        """A value the scene's ranges allow and the code cannot take (an overflow, a
        ValueError of a builder or of the first solve): bad input, exit code 2, naming
        the keys the command line set (``--log-level debug`` shows where it failed)."""
        text = str(exc).strip().splitlines()
        why = f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
        keys = [o.split("=", 1)[0].strip() + "=" + o.split("=", 1)[1].strip()
                for o in self.scene.overrides if "=" in o]
        told = (f"; the keys set on the command line: {', '.join(keys)}" if keys else
                f"; check the values of the scene {self.scene.source}")
        return SceneError(f"{what} with these values ({why}){told}")

    def _check_out_path(self) -> None:
        """A name the system cannot take (too long, under a file, unreadable) is refused
        before anything is built."""
        try:
            os.stat(self.out_dir)
        except FileNotFoundError:
            pass
        except OSError as exc:
            code = exc.errno
            name = errno_mod.errorcode.get(code, "") if code else ""
            why = ("a parent of it is a file, not a directory" if code == errno_mod.ENOTDIR
                   else f"{exc.strerror or exc}{f' ({name})' if name else ''}")
            raise RunDirectoryError(f"output directory {str(self.out_dir)!r} cannot be "
                                    f"used: {why}; give another --out") from None

    def _make_out_dir(self) -> None:
        """Create the output directory (and its missing parents), remembering which were
        created so that a set-up that fails can take them away again."""
        missing = []
        p = self.out_dir
        while not p.exists() and p != p.parent:
            missing.append(p)
            p = p.parent
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            code = exc.errno
            name = errno_mod.errorcode.get(code, "") if code else ""
            raise RunDirectoryError(
                f"cannot create the output directory {str(self.out_dir)!r}: "
                f"{exc.strerror or exc}{f' ({name})' if name else ''}; give a writable "
                "--out") from None
        self._created_dirs = missing  # deepest first

    def _clean_stale_temporaries(self) -> None:
        """Temporary files of a writer that was killed (``kill -9`` inside a write): only
        ever written by a run holding the lock, which this one now holds, so they are
        debris; removed, never read."""
        for p in remove_stale_temporaries(self.out_dir):
            self.warnings.append(f"removed {p.name}, the temporary file of an interrupted "
                                 "write")

    #: what a run writes into its directory, removed by ``--overwrite`` before it starts
    RUN_FILES = ("snap_*.h5", "checkpoint.h5", "timeseries.h5", "analysis.json", "scene.toml",
                 "gw.h5", "*.png", "*.pdf", "*.svg")

    def _remove_previous_run(self) -> None:
        for pattern in self.RUN_FILES:
            for p in self.out_dir.glob(pattern):
                if p.is_file():
                    try:
                        p.unlink()
                    except OSError as exc:
                        raise RunDirectoryError(
                            f"--overwrite: cannot remove {str(p)!r}: "
                            f"{exc.strerror or exc}") from None

    def _check_empty(self) -> None:
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise RunDirectoryError(f"output directory {str(self.out_dir)!r} is a file, "
                                    "not a directory")
        if self.out_dir.is_dir() and not self.overwrite and any(
                p.name != LOCK_NAME and not is_temporary(p.name)
                for p in self.out_dir.iterdir()):
            raise SceneError(f"output directory {str(self.out_dir)!r} is not empty "
                             "(use --resume to continue it, --overwrite to replace it, "
                             "or another --out)")

    def close(self) -> None:
        """Release the output directory's lock (``execute`` does at its end; a
        :meth:`setup` called on its own holds the lock until ``close``, the end of a
        ``with Run(...) as run:`` block, or the object's collection).  A fresh run that
        wrote nothing but its ``scene.toml`` -- its set-up or first step failed -- takes
        that and the directories it created away, so the same command can run again."""
        if not self.resume and self.snapshot_index == 0 \
                and self.last_checkpoint_step is None and not self._wrote_timeseries:
            if getattr(self, "_wrote_scene", False):
                with contextlib.suppress(OSError):
                    (self.out_dir / "scene.toml").unlink()
            self.lock.release()
            for d in getattr(self, "_created_dirs", ()):
                with contextlib.suppress(OSError):
                    d.rmdir()  # only if empty
        self.lock.release()

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:  # a Run dropped after setup() alone does not keep its directory locked
            self.lock.release()
        except Exception:  # noqa: BLE001, S110 - interpreter shutdown, half-built object
            pass

    # ---------------------------------------------------------------- checkpoint
    def checkpoint_tree(self) -> dict[str, Any]:
        st = self.hydro.state()
        metric_state = self.metric.to_state() if self.metric is not None else None
        tree = {
            "run": {"t": self.t, "step": self.step, "dt_prev": self.dt_prev,
                    "next_output_time": self.next_output_time,
                    "snapshot_index": self.snapshot_index,
                    "last_snapshot_step": self.last_snapshot_step,
                    "initial_metric_given": int(getattr(self, "_initial_metric_given", True)),
                    "eos_options": json.dumps(options_to_dict(self.eos.options)),
                    "eos_name": self.scene.eos.name,
                    "initial_info": json.dumps(self.initial_info, default=str)},
            "particles": {f.name: getattr(st, f.name) for f in dataclasses.fields(st)},
            "hydro": self.hydro.extra_state(),
            "integrator": self.integrator.to_tree(),
            "backreaction": self.backreaction.extra_state(),
            "metric": metric_state if metric_state is not None else {"none": 1},
            "metric_at_particles": _metric_at_to_tree(self.metric_at_prev),
            "layout": layout_to_tree(self.layout) if self.layout is not None else {"none": 1},
            "timeseries": self.timeseries.arrays(),
            "analysis": self.analysis.state() if self.analysis is not None else {},
        }
        return tree

    def write_checkpoint(self) -> None:
        write_checkpoint(self.out_dir / "checkpoint.h5", self.checkpoint_tree(), self.provenance())
        self.last_checkpoint_step = self.step
        self.last_checkpoint_t = self.t

    def _load_checkpoint(self, path: Path) -> None:
        tree, prov = read_checkpoint(path)
        if not tree.pop("_verified", False):
            self.warnings.append(f"{path} carries no checksum (written by an older cfframe): "
                                 "its contents were not verified")
        self.warnings.extend(check_resume_scene(_checkpoint_scene(prov, path), self.scene))
        try:
            self._restore(tree, path)
        except CFFrameError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
            msg = str(exc).strip().splitlines()
            raise CheckpointError(f"checkpoint {str(path)!r} is incomplete or damaged "
                                  f"({type(exc).__name__}: {msg[0] if msg else ''}); it "
                                  "cannot be resumed from") from None

    def _restore(self, tree: dict[str, Any], path: Path) -> None:
        r = tree["run"]
        self.t, self.step, self.dt_prev = float(r["t"]), int(r["step"]), float(r["dt_prev"])
        self.next_output_time = float(r["next_output_time"])
        self.snapshot_index = int(r["snapshot_index"])
        self.last_snapshot_step = int(r["last_snapshot_step"])
        self._initial_metric_given = bool(r.get("initial_metric_given", 1))
        self.initial_info = json.loads(r.get("initial_info", "{}"))
        from .options import build_options

        eos_cls = registry.load("eos", r["eos_name"])
        self.eos = eos_cls(build_options(eos_cls.Options, json.loads(r["eos_options"])))
        state = ParticleState(**tree["particles"])
        self.hydro.restore(state, tree.get("hydro", {}), self.seam_eos, self.symmetry)
        self.integrator = Leapfrog(self.hydro)
        if "integrator" in tree:
            self.integrator.restore(tree["integrator"])
        elif self.step > 0:
            raise SceneError(f"--resume: {path} was written by a cfframe before the "
                             "second-order step (no integrator state); rerun from t = 0")
        self.dt_prev = self.integrator.dt_prev if "integrator" in tree else self.dt_prev
        self.backreaction.restore(tree.get("backreaction", {}))
        mstate = tree.get("metric", {})
        self.metric = None if (not mstate or "none" in mstate) else \
            self.solver.metric_from_state(mstate)
        if self.metric is None and self.step > 0:
            self.warnings.append("the field solver cannot restore its metric from a "
                                 "checkpoint: the first solve after resume starts cold, so "
                                 "the continuation is not bit-identical")
        self.metric_at_prev = _metric_at_from_tree(tree["metric_at_particles"])
        lstate = tree.get("layout", {})
        self.layout = None if (not lstate or "none" in lstate) else layout_from_tree(lstate)
        ts = tree.get("timeseries", {})
        self.timeseries = TimeSeries.from_arrays(ts) if ts else TimeSeries()
        if self.analysis is not None:
            self.analysis.restore(tree.get("analysis", {}))
        self.last_checkpoint_step, self.last_checkpoint_t = self.step, self.t

    # ---------------------------------------------------------------- one step
    def _solve(self, layout) -> Metric:
        t0 = time.perf_counter()
        try:
            metric = self.solver.solve(self._sampler, self.seam_eos, layout,
                                       previous=self.metric)
        except FieldSolveError as exc:
            exc.time = self.t
            raise
        if not metric.record.converged:
            raise FieldSolveError(f"field solve did not converge at t = {self.t:.6g} "
                                  f"(residual {metric.record.residual:.3e})",
                                  metric.record.residual_history, metric.record.iterations,
                                  self.t)
        self.field_iterations_step += metric.record.iterations
        self.field_wall_step += time.perf_counter() - t0
        self.metric = metric
        return metric

    @property
    def _sampler(self):
        fn = getattr(self, "_sampler_fn", None)
        if fn is None or getattr(self, "_sampler_of", None) is not self.hydro:
            self._sampler_fn = fn = _checked_sampler(self.hydro.sample, self._labels.get(
                "hydro") or plugin_label("hydro", self.hydro))
            self._sampler_of = self.hydro
        return fn

    def _label(self, kind: str) -> str:
        if kind not in self._labels:
            comp = getattr(self, {"field_solver": "solver"}.get(kind, kind))
            self._labels[kind] = plugin_label(kind, comp)
        return self._labels[kind]

    def _check(self, kind: str, quantity: str, arr) -> None:
        """A plugin's per-particle output must be finite (names the plugin)."""
        a = np.asarray(arr)
        if a.size and a.dtype.kind in "fc" and not np.isfinite(a).all():
            check_plugin_output(self._label(kind), quantity, a, _ids(self.hydro))

    def _metric_at_particles(self, metric: Metric) -> MetricAtPoints:
        m_at = metric.at(np.array(self.hydro.positions))
        for f in dataclasses.fields(m_at):
            v = getattr(m_at, f.name)
            if v is not None:
                self._check("field_solver", f"metric {f.name}", v)
        return m_at

    def _is_final(self) -> bool:
        r = self.scene.run
        return self.t >= r.t_end * (1 - _EPS) - _EPS or self.step >= r.max_steps

    def _layout(self):
        """This step's layout from the particles; a change of the number of bodies is
        reported to the ``cfframe_layout_changed`` hook before the solve on it."""
        layout = compute_layout(self.hydro, self.symmetry, self.scene.layout,
                                previous=self.layout)
        if layout_changed(self.layout, layout):
            self.pm.hook.cfframe_layout_changed(run=self, before=self.layout, after=layout)
        self.layout = layout
        return layout

    def observe(self) -> tuple[StepInfo, np.ndarray]:
        """Steps 1-4 up to the accelerations and diagnostics at the current state."""
        wall0 = time.perf_counter()
        self.field_iterations_step = 0
        self.field_wall_step = 0.0
        self.integrator.begin(self.metric_at_prev)
        layout = self._layout()
        metric = self._solve(layout)
        m_at = self._metric_at_particles(metric)
        # the hydro re-solves its thermodynamics with this metric (SPH: in acceleration)
        acc = self.hydro.acceleration(m_at)
        self._check("hydro", "acceleration", acc)
        br = self.backreaction.acceleration(self.t, self.hydro, metric, m_at)
        self._check("backreaction", "acceleration", br.acceleration)
        acc = acc + br.acceleration
        _check_finite("acceleration", acc, self.hydro)
        vel_sync = self.integrator.synchronise(acc, m_at)
        self._check("hydro", "velocity", vel_sync)
        state = self.hydro.state()
        u_sync = state.u_tilde
        gamma_sync = self._synchronised_lorentz_factor(state, m_at)
        row = {"t": self.t, "step": self.step}
        row.update(layout_row(layout))
        row.update(core_diagnostics(state=state, hydro=self.hydro, eos=self.seam_eos,
                                    metric=metric,
                                    metric_at=m_at, u_tilde_sync=u_sync, velocities=vel_sync,
                                    symmetry=self.symmetry,
                                    omega_estimator=omega_estimator_of(self.backreaction)))
        for k, v in br.record.items():
            row[k] = v
        final = self._is_final()
        output = final or self.t >= self.next_output_time * (1 - _EPS) - _EPS
        state.u_tilde = u_sync
        quantities = {k: np.array(v, copy=True) for k, v in
                      self._particle_quantities().items()}
        quantities["lorentz_factor"] = gamma_sync
        info = StepInfo(step=self.step, t=self.t, dt=0.0, row=row, output=output, final=final,
                        metric=metric, metric_at=m_at, velocities=vel_sync, u_tilde=u_sync,
                        lorentz_factor=gamma_sync, state=state, quantities=quantities,
                        layout=layout)
        for extra in self.pm.hook.cfframe_diagnostics(run=self, step=info):
            if extra:
                row.update(extra)
        self._observe_wall = time.perf_counter() - wall0
        return info, acc

    def _particle_quantities(self) -> ParticleQuantities:
        """The hydro's particle quantities, each checked to be finite."""
        q = ParticleQuantities.of(self.hydro.particle_quantities())
        for k, v in q.items():
            if v is not None:
                self._check("hydro", k, v)
        return q

    def _synchronised_lorentz_factor(self, state, m_at):
        """gamma_n (Eq. 12) of the synchronised u~ (the hydro's values are of its force
        pass, at the predicted u~)."""
        rho_star = self._particle_quantities().rho_star
        if rho_star is None:
            return np.ones(state.n)
        from .physics import cf

        sol = cf.lorentz_factor(rho_star, state.entropy, state.u_tilde, m_at.conformal_factor,
                                self.seam_eos)
        return sol.gamma_n

    def choose_dt(self, m_at: MetricAtPoints) -> float:
        r = self.scene.run
        cfl = float(self.hydro.timestep(m_at))
        if not cfl > 0:  # NaN, zero or negative; inf (nothing limits the step) is fine
            raise PluginOutputError(f"{self._label('hydro')} returned the time step {cfl!r} "
                                    f"at t = {self.t:.6g} (step {self.step}); expected a "
                                    "positive number (or inf)", plugin=self._label("hydro"),
                                    quantity="time step")
        if r.dt_fixed > 0:
            if r.dt_fixed > cfl and not r.dt_fixed_over_cfl:
                raise SceneError(f"run.dt_fixed = {r.dt_fixed!r} exceeds the CFL step "
                                 f"{cfl:.6g} at t = {self.t:.6g} (step {self.step}); set "
                                 "run.dt_fixed_over_cfl = true to force it")
            return r.dt_fixed
        dt = min(cfl, r.dt_max)
        if not (dt > 0 and math.isfinite(dt)):
            raise NonFiniteError(f"time step {dt!r} at t = {self.t:.6g} is not positive and "
                                 "finite", quantity="dt")
        return dt

    def advance(self, info: StepInfo, acc: np.ndarray) -> float:
        """Steps 4-5: kick, re-solve, velocities, drift."""
        dt = self.choose_dt(info.metric_at)
        self.integrator.kick(dt, acc)
        self.integrator.predict_midpoint(dt, info.velocities, info.metric_at)
        layout = self._layout()
        metric2 = self._solve(layout)
        m_at2 = self._metric_at_particles(metric2)
        v = self.hydro.velocity(m_at2)
        self._check("hydro", "velocity", v)
        self.integrator.drift(dt, v)
        self._check("hydro", "position", self.hydro.positions)
        self.metric_at_prev = m_at2
        self.dt_prev = dt
        self.t = self.t + dt
        self.step += 1
        return dt

    # ---------------------------------------------------------------- output
    def write_snapshot(self, info: StepInfo) -> Path:
        path = self.out_dir / snapshot_name(self.snapshot_index)
        write_snapshot(path, time=info.t, step=info.step, state=info.state,
                       velocities=info.velocities, quantities=info.quantities,
                       metric=info.metric_at, symmetry=self.symmetry,
                       provenance=self.provenance(),
                       layout=None if info.layout is None else layout_geometry(info.layout),
                       images=self.scene.run.snapshot_images)
        self.snapshot_index += 1
        self.last_snapshot_step = info.step
        self._advance_output_time(info.t)
        self.pm.hook.cfframe_snapshot_written(run=self, path=path)
        return path

    def _advance_output_time(self, t: float) -> None:
        """The next output time after ``t``: whole cadences added one by one as ever, but
        a cadence far below the step (``run.output_every = 1e-12``: 10^12 additions) jumps,
        and one below round-off of the time moves to just after ``t``."""
        threshold = t * (1 + _EPS) + _EPS
        every = self.output_every
        if self.next_output_time > threshold:
            return
        behind = math.floor((threshold - self.next_output_time) / every)
        if behind > 64:
            self.next_output_time += behind * every
        while self.next_output_time <= threshold:
            nxt = self.next_output_time + every
            if not nxt > self.next_output_time:  # lost in round-off
                nxt = math.nextafter(threshold, math.inf)
            self.next_output_time = nxt

    def write_timeseries(self) -> None:
        self.timeseries.write(self.out_dir / "timeseries.h5", self.provenance())
        self._wrote_timeseries = True

    # ---------------------------------------------------------------- the loop
    def execute(self) -> int:
        """Run to the end; returns the exit status (0, 3 field solve failed, 4 non-finite).

        The output directory is locked (:class:`~cfframe.io.lock.RunLock`) from the set-up
        to the return, whatever the outcome.  SIGINT and SIGTERM during the steps stop the
        run at the end of the step with a checkpoint (:class:`~cfframe.errors.Interrupted`,
        exit code 130 / 143); an output that cannot be written (a full disk) raises
        :class:`~cfframe.errors.OutputWriteError` (exit code 2) with the last checkpoint
        intact."""
        try:
            with self._stop:
                return self._execute()
        except MemoryError as exc:
            raise self._memory_error(exc) from None
        finally:
            self.close()

    def _memory_error(self, exc: MemoryError) -> SceneError:
        """Out of memory: a bad environment for what the scene asks (exit code 2)."""
        text = str(exc).strip().splitlines()
        why = f"MemoryError: {text[0]}" if text else "MemoryError"
        where = (f"at t = {self.t:.6g} (step {self.step})" if self.integrator is not None
                 else "while building the initial data")
        n = getattr(self.scene.initial_data.options, "particles", None)
        hint = f"[initial_data] particles = {n!r}" if n is not None else "the particles"
        return SceneError(f"out of memory {where} ({why}): the scene needs more memory than "
                          f"this machine has; give fewer {hint}, or a coarser field solver")

    def _execute(self) -> int:
        threads = self.scene.run.threads
        started = False
        try:
            if self.integrator is None:  # not set up by a call of setup() already
                self.setup()
            with blas_threads(threads), numba_threads(threads):
                self.pm.hook.cfframe_run_start(run=self)
                started = True
                status = self._steps()
                self.status = status
                self._stop.deferred, self._stop.phase = False, "finish"
                self._finish(status)
                self.pm.hook.cfframe_run_end(run=self, status=status)
                started = False
        except BaseException as exc:
            code = getattr(exc, "exit_code", 130 if isinstance(exc, KeyboardInterrupt) else 1)
            self.status = code if isinstance(code, int) else 1
            if isinstance(exc, OutputWriteError):
                raise self._write_failure(exc) from None
            if not isinstance(exc, CFFrameError | KeyboardInterrupt | MemoryError) \
                    and disk_errno(exc, writes_only=True):
                raise self._write_failure(output_write_error(
                    getattr(exc, "filename", None) or self.out_dir, exc)) from None
            raise
        finally:
            if started:  # the progress display and other hooks see the end of a failed run
                with contextlib.suppress(Exception):
                    self.pm.hook.cfframe_run_end(run=self, status=self.status)
        return status

    def _steps(self) -> int:
        """The steps, to the end or to the first failure (3, 4); an interrupt raises."""
        self._stop.deferred, self._stop.phase = True, "steps"
        try:
            while True:
                if self.step == 0 and not self.resume:
                    try:  # a value that fails the very first solve is bad input
                        info, acc = self.observe()
                    except CFFrameError:
                        raise
                    except _VALUE_ERRORS as exc:
                        raise self._bad_values("the first step (t = 0) fails", exc) from exc
                else:
                    info, acc = self.observe()
                if not info.final:
                    dt = self.advance(info, acc)
                    info.dt = dt
                info.row["dt"] = info.dt
                info.row["field_iterations"] = self.field_iterations_step
                info.row["field_residual"] = self.metric.record.residual
                info.row["wall_time"] = time.perf_counter() - self.started_wall
                self.timeseries.append(info.row)
                if self.analysis is not None:
                    self.analysis.step(self, info)
                self.last_step = info
                self.pm.hook.cfframe_step_end(run=self, step=info)
                if not info.final:
                    ck = self.scene.run.checkpoint_every
                    if (ck and self.step % ck == 0) or self._is_final():
                        self.write_checkpoint()
                if self._stop.received is not None:  # the safe point: a step boundary
                    self._interrupted(final=info.final)
                if info.final:
                    break
        except FieldSolveError as exc:
            hist = ", ".join(f"{r:.2e}" for r in exc.residual_history[-8:])
            self.message = (f"field solve failed at t = {self.t:.6g} (step {self.step}) "
                            f"after {exc.iterations} iterations: {exc}; last residuals: "
                            f"[{hist}]")
            self._write_final_after_failure()
            return exc.exit_code
        except (NonFiniteError, ParticleError, PluginOutputError) as exc:
            self.message = f"invalid state at t = {self.t:.6g} (step {self.step}): {exc}"
            self._write_final_after_failure(snapshot=False)
            return exc.exit_code
        return 0

    def _finish(self, status: int) -> None:
        """The analysis (headline numbers, figures) and ``analysis.json``."""
        if self.analysis is None or not self.timeseries.n:
            return
        # a failed run still leaves a record worth comparing (dust collapse)
        try:
            self.headline = self.analysis.finish(self) or {}
        except (KeyboardInterrupt, OutputWriteError):
            raise
        except Exception as exc:  # noqa: BLE001 - keep the failure's own message
            if status == 0 or disk_errno(exc, writes_only=True):
                raise
            self.headline = {"analysis_failed": f"{type(exc).__name__}: {exc}"}
        atomic_write_text(self.out_dir / "analysis.json",
                          json.dumps(_jsonable(self.headline), indent=2) + "\n",
                          "the headline numbers")

    def _interrupted(self, final: bool) -> None:
        """A stop signal arrived during this step: checkpoint the state at its end (a
        final step has its checkpoint from the step before), write the time series, and
        raise :class:`~cfframe.errors.Interrupted`."""
        signum = self._stop.received
        if not final and self.last_checkpoint_step != self.step:
            self.write_checkpoint()
        if self.timeseries.n:
            self.write_timeseries()
        done = self.last_checkpoint_step is not None
        where = f"t = {self.t:.6g} (step {self.step})"
        raise Interrupted(
            f"{_signal_name(signum)}: stopped at {where}; " + (
                f"checkpoint written at step {self.last_checkpoint_step}: continue with "
                "--resume" if done else "no checkpoint was written"), signum,
            checkpointed=done)

    def _write_failure(self, exc: OutputWriteError) -> OutputWriteError:
        """The write error with where the run was and what is left to resume from (a
        checkpoint is written atomically: the last whole one survives a failed write)."""
        if self.last_checkpoint_step is not None:
            left = (f"the last checkpoint (step {self.last_checkpoint_step}, t = "
                    f"{self.last_checkpoint_t:.6g}) is intact: free space, then --resume")
        else:
            left = "no checkpoint has been written yet: free space and run again"
        return OutputWriteError(f"{exc} (the run had reached t = {self.t:.6g}, step "
                                f"{self.step}); {left}", exc.filename, exc.errno)

    def _write_final_after_failure(self, snapshot: bool = True) -> None:
        """Final snapshot (the last converged metric at the particles) and the time series
        (beside a snapshot even with no rows: its provenance says what ran; a run that
        failed in its first step with nothing written leaves no time series either, so its
        directory can be removed)."""
        if snapshot:
            with contextlib.suppress(Exception):
                state = self.hydro.state()
                m_at = None
                if self.metric is not None:
                    with contextlib.suppress(Exception):
                        m_at = self.metric.at(np.array(self.hydro.positions))
                path = self.out_dir / snapshot_name(self.snapshot_index)
                write_snapshot(path, time=self.t, step=self.step, state=state,
                               quantities=dict(ParticleQuantities.of(
                                   self.hydro.particle_quantities())), metric=m_at,
                               symmetry=self.symmetry, provenance=self.provenance(),
                               images=self.scene.run.snapshot_images)
                self.snapshot_index += 1
                self.pm.hook.cfframe_snapshot_written(run=self, path=path)
        if self.timeseries.n or self.snapshot_index > 0:
            try:
                self.write_timeseries()
            except OutputWriteError as exc:
                self.message += f" (and the time series could not be written: {exc})"

    @property
    def outputs_left(self) -> bool:
        """Whether the run left files in its directory (a fresh run that failed before
        writing anything but its scene leaves none: :meth:`close`)."""
        return self.out_dir.is_dir() and any(
            p.name != LOCK_NAME and not is_temporary(p.name) for p in self.out_dir.iterdir())


def _checkpoint_scene(prov: dict[str, Any], path: Path) -> dict[str, Any]:
    """The resolved scene table a checkpoint was written with.  A checkpoint of a cfframe
    whose hand-written TOML writer produced invalid text is read through the scene text,
    preset and overrides it also records."""
    import tomllib

    from .scene import loads_scene

    text = prov.get("scene_resolved_toml", "")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        pass
    try:
        return loads_scene(prov.get("scene_toml", ""), tuple(prov.get("overrides", ())),
                           preset=prov.get("preset") or None).resolved
    except SceneError as exc:
        raise CheckpointError(f"checkpoint {str(path)!r}: the scene it records cannot be read "
                              f"back ({exc}), so a resume cannot be checked against it") from None


def _flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


_UNSET = object()
#: keys outside ``[run]`` that only describe the scene (may change on resume)
RESUME_SAFE_SCENE_KEYS = ("scene.description", "scene.paper")


def _show(v) -> str:
    return "(not set)" if v is _UNSET else repr(v)


def check_resume_scene(old: dict[str, Any], new: Scene) -> list[str]:
    """Refuse (:class:`~cfframe.errors.SceneError` naming the first key) a resumed scene
    that differs from the checkpoint's in a key that changes the physics or the units;
    return warnings for the keys that may change but break bit-identity (``run.threads``).

    Only ``[run]`` keys in :data:`cfframe.scene.RESUME_SAFE_RUN_KEYS` may differ; the run
    table is compared as validated options (``t_end = 1`` and ``1.0`` are the same), every
    other key as written."""
    from .options import build_options

    safe = ", ".join([*(f"run.{k}" for k in RESUME_SAFE_RUN_KEYS), *RESUME_SAFE_SCENE_KEYS])

    def refuse(key, was, now):
        raise SceneError(f"--resume: {key} = {_show(now)} differs from the checkpoint's "
                         f"{_show(was)}; it changes the physics or the units of the run "
                         f"(keys that may change on resume: {safe}); start a new run "
                         "(another --out, or --overwrite) instead")

    old = dict(old)
    old_run = old.pop("run", {}) or {}
    new_tables = {k: v for k, v in new.resolved.items() if k != "run"}
    a, b = _flatten(old), _flatten(new_tables)
    for key in sorted(set(a) | set(b)):
        was, now = a.get(key, _UNSET), b.get(key, _UNSET)
        if was != now and key not in RESUME_SAFE_SCENE_KEYS:
            refuse(key, was, now)
    warnings = []
    try:
        was_run = build_options(RunOptions, old_run, where="run")
    except SceneError:
        was_run = None
    for f in dataclasses.fields(RunOptions):
        if was_run is not None:
            was, now = getattr(was_run, f.name), getattr(new.run, f.name)
        else:
            was = old_run.get(f.name, _UNSET)
            now = new.resolved.get("run", {}).get(f.name, _UNSET)
        if was == now:
            continue
        if f.name not in RESUME_SAFE_RUN_KEYS:
            refuse(f"run.{f.name}", was, now)
        if f.name == "threads":
            warnings.append(f"run.threads = {now!r} differs from the checkpoint's {was!r}: "
                            "the continuation is not bit-identical to an uninterrupted run")
    return warnings


def default_out_dir(scene: Scene) -> Path:
    """``runs/SCENE-PRESET``; a scene name that would put it elsewhere (a path separator,
    ``..``, an absolute path) is refused: give ``--out``."""
    name = f"{scene.name}-{scene.preset}"
    bad = ("/" in name or "\\" in name or "\x00" in name or scene.name in ("", ".", "..")
           or Path(name).is_absolute())
    out = RUNS_DIR / name
    # lexical (a runs/NAME-PRESET that is a symlink to another disk is fine)
    bad = bad or Path(os.path.normpath(out)).parent != Path(os.path.normpath(RUNS_DIR))
    if bad:
        raise RunDirectoryError(f"scene.name = {scene.name!r} cannot name the default output "
                                f"directory {str(RUNS_DIR)}/NAME-PRESET (it must be a plain "
                                "name without '/', '\\' or '..'); give --out DIR")
    return out


def _jsonable(x):
    from .io.provenance import jsonable

    return jsonable(x)


def _ids(hydro):
    try:
        return hydro.state().ids
    except Exception:  # noqa: BLE001 - only for the error message
        return None


def _check_finite(name: str, arr: np.ndarray, hydro) -> None:
    arr = np.asarray(arr)
    if arr.size and not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr.reshape(len(arr), -1)).all(1))
        i = int(bad[0])
        ids = _ids(hydro)
        pid = int(ids[i]) if ids is not None and i < len(ids) else i
        raise NonFiniteError(f"non-finite {name} of particle id {pid} ({len(bad)} particles "
                             "affected)", quantity=name, index=pid)


def _check_finite_metric(m: MetricAtPoints, hydro) -> None:
    for f in ("lapse", "conformal_factor", "shift"):
        _check_finite(f, getattr(m, f), hydro)


def _validate_initial(state: ParticleState) -> None:
    for name in ("positions", "u_tilde", "masses", "smoothing_length", "entropy"):
        arr = getattr(state, name)
        if not np.all(np.isfinite(arr)):
            i = int(np.flatnonzero(~np.isfinite(arr.reshape(len(arr), -1)).all(1))[0])
            raise SceneError(f"initial data: particle id {int(state.ids[i])} has a non-finite "
                             f"{name}")
    bad = np.flatnonzero(state.masses <= 0)
    if len(bad):
        raise SceneError(f"initial data: particle id {int(state.ids[bad[0]])} has a "
                         f"non-positive mass {state.masses[bad[0]]!r}")
    bad = np.flatnonzero(state.smoothing_length <= 0)
    if len(bad):
        raise SceneError(f"initial data: particle id {int(state.ids[bad[0]])} has a "
                         "non-positive smoothing length")
    if len(np.unique(state.ids)) != state.n:
        raise SceneError("initial data: particle ids are not unique")


def run(scene: Scene | str, out: str | Path | None = None, *, preset: str = "quick",
        overrides=(), resume: bool = False, quiet: bool = True, overwrite: bool = False) -> Run:
    """Evolve a scene (name, path or :class:`Scene`) into ``out``; returns the finished Run.

    ``run.status`` is the exit status (0 ok, 3 field solve failed, 4 invalid state).
    """
    from .scene import load_scene

    if not isinstance(scene, Scene):
        scene = load_scene(scene, overrides, preset=preset)
    elif overrides:
        scene = scene.with_overrides(overrides)
    out = resolve_out_dir(out, scene)
    r = Run(scene, out, resume=resume, quiet=quiet, overwrite=overwrite)
    r.execute()
    return r


def resolve_out_dir(out: str | Path | None, scene: Scene) -> Path:
    """The output directory of ``--out`` (an empty one is refused) or the default."""
    if out is None:
        return default_out_dir(scene)
    if not str(out).strip():
        raise RunDirectoryError("--out '': the output directory name is empty; give a "
                                "directory, or leave --out out for runs/SCENE-PRESET")
    return Path(out)
