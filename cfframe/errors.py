"""The exceptions cfframe raises, each tied to the process exit code the CLI returns."""

from __future__ import annotations

__all__ = [
    "CFFrameError",
    "SceneError",
    "OptionError",
    "PluginNotFoundError",
    "CheckpointError",
    "RunDirectoryError",
    "FieldSolveError",
    "NonFiniteError",
    "ParticleError",
    "PluginOutputError",
    "PluginLoadError",
    "OutputWriteError",
    "Interrupted",
    "EXIT_OK",
    "EXIT_INTERNAL",
    "EXIT_BAD_INPUT",
    "EXIT_FIELD_SOLVE",
    "EXIT_NON_FINITE",
    "EXIT_TASKS_FAILED",
    "EXIT_SIGINT",
    "EXIT_SIGTERM",
]

#: Exit codes of ``cfframe`` (documented in ``cfframe --help`` and docs/cli.md).
EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_FIELD_SOLVE = 3
EXIT_NON_FINITE = 4
#: ``cfframe sweep``: the sweep ran, and one or more of its tasks failed (named on stderr)
EXIT_TASKS_FAILED = 5
#: 128 + the signal number, as a shell reports a process ended by the signal
EXIT_SIGINT = 130
EXIT_SIGTERM = 143


class CFFrameError(Exception):
    """Base class of every error cfframe raises on purpose."""

    exit_code = EXIT_INTERNAL


class SceneError(CFFrameError, ValueError):
    """Bad input: a scene key, type, value or plugin name is not acceptable.

    The message is one line naming the key and the allowed values or range.
    Nothing is written when this is raised.
    """

    exit_code = EXIT_BAD_INPUT


class OptionError(SceneError):
    """An option of a component is unknown, of the wrong type or out of range."""


class PluginNotFoundError(SceneError, LookupError):
    """No installed entry point of that name in that group."""


class CheckpointError(SceneError):
    """A checkpoint cannot be resumed from: unreadable (truncated, empty, not HDF5), a
    group missing, or its checksum does not match its contents.  Exit code 2; the file is
    left as it is."""


class RunDirectoryError(SceneError):
    """The output directory cannot be used: empty name, outside ``runs/`` by the scene
    name, or locked by another run (the message names the lock file).  Exit code 2."""


class FieldSolveError(CFFrameError, RuntimeError):
    """The nonlinear CF iteration (or a linear solve inside it) did not converge.

    Carries the residual history so that the caller can report it.  A metric that did
    not converge is never returned silently.
    """

    exit_code = EXIT_FIELD_SOLVE

    def __init__(self, message: str, residual_history=None, iterations: int | None = None,
                 time: float | None = None):
        super().__init__(message)
        self.residual_history = list(residual_history or [])
        self.iterations = iterations
        self.time = time


class NonFiniteError(CFFrameError, FloatingPointError):
    """A non-finite value (NaN or inf) was found in the evolved state."""

    exit_code = EXIT_NON_FINITE

    def __init__(self, message: str, quantity: str | None = None, index: int | None = None):
        super().__init__(message)
        self.quantity = quantity
        self.index = index


class ParticleError(CFFrameError, ValueError):
    """A particle quantity is invalid (non-positive mass, collapsed smoothing length, ...).

    The message names the particle index and the quantity.  Raised while evolving it is
    an invalid state (exit code 4, like a non-finite one); initial data that fail these
    checks are reported as bad input by the scene layer instead.
    """

    exit_code = EXIT_NON_FINITE

    def __init__(self, message: str, quantity: str | None = None, index: int | None = None):
        super().__init__(message)
        self.quantity = quantity
        self.index = index


class PluginOutputError(CFFrameError):
    """A plugin returned a non-finite value where it enters the core (an EOS state, an
    acceleration, a velocity, a metric, a matter sample, a time step): the message names
    the plugin (seam, entry-point name, class) and the quantity.  Exit code 4, like a
    non-finite state.

    Deliberately not a ``FloatingPointError`` or ``ValueError``: numerical code that turns
    those into a failed iteration (a field solve's divergence, exit 3) must not swallow
    the report of the plugin that produced the value."""

    exit_code = EXIT_NON_FINITE

    def __init__(self, message: str, plugin: str | None = None, quantity: str | None = None,
                 index: int | None = None):
        super().__init__(message)
        self.plugin = plugin
        self.quantity = quantity
        self.index = index


class PluginLoadError(SceneError):
    """An installed plugin cannot be used: its entry point fails to import, or names
    something that is not a component of its seam (not a subclass, abstract methods
    left unimplemented).  The message names the distribution and the entry point.
    Exit code 2."""


class OutputWriteError(CFFrameError, OSError):
    """An output file could not be written: the disk or quota is full (ENOSPC, EDQUOT,
    EFBIG), the directory is read-only or not writable (EROFS, EACCES).  The file being
    written is left out (the previous version of it, e.g. the last checkpoint, is
    intact).  Exit code 2 (a bad environment)."""

    exit_code = EXIT_BAD_INPUT

    def __init__(self, message: str, path=None, errno: int | None = None):
        super().__init__(message)
        self.message = message
        self.errno = errno
        self.filename = None if path is None else str(path)

    def __str__(self) -> str:  # not OSError's "[Errno N] ..." form
        return self.message


class Interrupted(KeyboardInterrupt):
    """The run was stopped by SIGINT (Ctrl-C, exit code 130) or SIGTERM (exit code 143),
    after writing a checkpoint at a step boundary when ``checkpointed``.

    A ``KeyboardInterrupt`` so that no ``except Exception`` on the way swallows it."""

    def __init__(self, message: str, signum: int, checkpointed: bool = False):
        super().__init__(message)
        self.signum = int(signum)
        self.checkpointed = checkpointed

    @property
    def exit_code(self) -> int:
        return 128 + self.signum
