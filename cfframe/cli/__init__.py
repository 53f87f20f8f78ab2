"""The ``cfframe`` command line: plugins, scenes, run, bench, gw, compare, qe-sequence,
sweep.

The parser and :func:`main` (the ``cfframe`` console script, and ``python -m cfframe.cli``)
live here; each command's handler lives in its own module: :mod:`.plugins`, :mod:`.scenes`,
:mod:`.run`, :mod:`.bench`, and :mod:`.gw`, :mod:`.compare`, :mod:`.qe_sequence`,
:mod:`.sweep` (which also register their own arguments: ``add_parser(subparsers)`` and
``run(args) -> int``).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import traceback

from ..errors import EXIT_BAD_INPUT, EXIT_INTERNAL, CFFrameError, Interrupted, SceneError
from ..version import __version__
from .bench import cmd_bench
from .plugins import cmd_plugins
from .run import cmd_run
from .scenes import cmd_scenes

EPILOG = """\
exit codes:
  0  success
  1  internal error (a bug: rerun with --log-level debug for the traceback and
     report it)
  2  bad input: unknown scene/section/key/plugin, wrong type, out-of-range value,
     missing key, unreadable scene file; a --resume that changes a physics or unit key,
     a damaged checkpoint, an output directory locked by another run or steered outside
     runs/, a plugin that cannot be loaded (one line naming it; nothing is written); a
     bad environment: a full disk or quota, a read-only or unwritable directory (the
     file being written is left out, the last checkpoint is intact)
  3  a field solve did not converge (final snapshot and time series written; the
     message gives the time and the residual history)
  4  non-finite or invalid particle state, or a plugin (EOS, hydro, field solver,
     back-reaction) returned NaN/inf: the message names it (the time series is written)
  5  cfframe sweep: one or more tasks failed (each named, with its error; the others ran)
  130  interrupted (SIGINT, Ctrl-C): a checkpoint is written at the end of the step;
     --resume continues it
  143  terminated (SIGTERM): as 130
see docs/failure-modes.md
"""

#: optional subcommands living in their own modules: module must define
#: ``add_parser(subparsers)`` and ``run(args) -> int``
_SUBCOMMAND_MODULES = {"cfframe.cli.gw": "gw", "cfframe.cli.compare": "compare",
                       "cfframe.cli.qe_sequence": "qe-sequence", "cfframe.cli.sweep": "sweep"}


def build_parser() -> tuple[argparse.ArgumentParser, dict]:
    p = argparse.ArgumentParser(
        prog="cfframe", formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG,
        description="Relativistic SPH in conformally flat gravity: run the paper's scenes, "
                    "list plugins, benchmark hot paths.")
    p.add_argument("--version", action="version", version=f"cfframe {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    handlers = {}

    sp = sub.add_parser("plugins", help="installed components, initial-data kinds and "
                        "analyses (group, name, distribution, version)")
    sp.add_argument("--json", action="store_true", help="machine-readable list")
    handlers["plugins"] = cmd_plugins

    sp = sub.add_parser("scenes", help="built-in scenes, one line each")
    sp.add_argument("--json", action="store_true")
    handlers["scenes"] = cmd_scenes

    sp = sub.add_parser("run", help="evolve a scene", epilog=EPILOG,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.add_argument("scene", help="built-in scene name (see 'cfframe scenes') or FILE.toml")
    sp.add_argument("--preset", default="quick", choices=("quick", "paper"),
                    help="preset table of the scene to apply (default: quick)")
    sp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                    help="override a scene key (repeatable), e.g. --set "
                         "field_solver.name=multigrid --set run.t_end=10")
    sp.add_argument("--out", metavar="DIR", help="output directory "
                    "(default: runs/SCENE-PRESET)")
    sp.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.h5")
    sp.add_argument("--overwrite", action="store_true", help="replace an existing run in DIR")
    sp.add_argument("--quiet", action="store_true", help="no progress display")
    sp.add_argument("--json", action="store_true", help="print the outcome and headline "
                    "numbers as one JSON object on stdout (progress stays on stderr)")
    sp.add_argument("--print-config", action="store_true", help="print the resolved scene "
                    "(preset and --set applied) as TOML and exit without running")
    handlers["run"] = cmd_run

    sp = sub.add_parser("bench", help="benchmarks of the hot paths, each beside a baseline "
                        "measured in the same process")
    sp.add_argument("names", nargs="*", help="benchmark names or prefixes (default: all)")
    sp.add_argument("--json", action="store_true", help="print a JSON list of records")
    sp.add_argument("--repeat", type=int, default=5, help="repeats per timing (median)")
    sp.add_argument("--list", action="store_true", help="list the registered benchmarks")
    handlers["bench"] = cmd_bench

    for modname, command in _SUBCOMMAND_MODULES.items():
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue
            raise
        mod.add_parser(sub)
        handlers[command] = mod.run
    _add_logging_options(p, top=True)
    for sp in sub.choices.values():  # every command, whichever module registered it
        _add_logging_options(sp, top=False)
    return p, handlers


LOG_LEVELS = ("debug", "info", "warning", "error", "critical")
_NOISY_LOGGERS = ("matplotlib", "numba", "PIL", "h5py", "asyncio", "fsspec", "urllib3")


def _add_logging_options(parser: argparse.ArgumentParser, *, top: bool) -> None:
    """``--log-level LEVEL`` and ``-v`` (info; ``-vv`` debug) on the parser; on a
    subcommand's parser they default to SUPPRESS, so ``cfframe -v run`` and ``cfframe run
    -v`` both work."""
    taken = set(parser._option_string_actions)  # a command's own options come first
    default = {} if top else {"default": argparse.SUPPRESS}
    if "--log-level" not in taken:
        parser.add_argument("--log-level", choices=LOG_LEVELS, type=str.lower,
                            help="logging level of cfframe and its plugins (default: "
                                 "warning; debug also prints the traceback of any error)",
                            **({"default": None} if top else default))
    flags = [f for f in ("-v", "--verbose") if f not in taken]
    if flags:
        parser.add_argument(*flags, dest="verbose", action="count",
                            help="more log output: -v info, -vv debug",
                            **({"default": 0} if top else default))


class _Formatter(logging.Formatter):
    def format(self, record):
        record.levelname_lower = record.levelname.lower()
        return super().format(record)


class _StderrHandler(logging.StreamHandler):
    """A handler writing to whatever ``sys.stderr`` is when a record is emitted."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value):
        pass


def configure_logging(level: str | None, verbose: int = 0) -> int:
    """Standard :mod:`logging` to stderr, one line per record (``cfframe: warning:
    [cfframe.sph] ...``); returns the level."""
    if level:
        lvl = getattr(logging, level.upper())
    else:
        lvl = {0: logging.WARNING, 1: logging.INFO}.get(verbose or 0, logging.DEBUG)
    handler = _StderrHandler()
    handler.setFormatter(_Formatter("cfframe: %(levelname_lower)s: [%(name)s] %(message)s"))
    root = logging.getLogger()
    for h in list(root.handlers):
        if isinstance(h, _StderrHandler):
            root.removeHandler(h)
    root.addHandler(handler)
    root.setLevel(lvl)
    for noisy in _NOISY_LOGGERS:  # their debug output is not cfframe's
        logging.getLogger(noisy).setLevel(max(lvl, logging.WARNING))
    return lvl


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else ""


def main(argv=None) -> int:
    parser, handlers = build_parser()
    args = parser.parse_args(argv)
    level = configure_logging(getattr(args, "log_level", None), getattr(args, "verbose", 0))
    debug = level <= logging.DEBUG
    if not args.command:
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return int(handlers[args.command](args) or 0)
    except SceneError as exc:
        if debug:
            traceback.print_exc()
        print(f"cfframe: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except CFFrameError as exc:
        if debug:
            traceback.print_exc()
        print(f"cfframe: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except Interrupted as exc:
        if debug:  # where it was stopped
            traceback.print_exc()
        print(f"cfframe: interrupted: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("cfframe: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - exit code 1: a bug
        if debug:
            traceback.print_exc()
            print(f"cfframe: internal error (a bug; please report it with the traceback "
                  f"above): {type(exc).__name__}: {_first_line(exc)}", file=sys.stderr)
        else:
            print(f"cfframe: internal error (a bug): {type(exc).__name__}: "
                  f"{_first_line(exc)}; rerun with --log-level debug for the traceback "
                  "and report it", file=sys.stderr)
        return EXIT_INTERNAL

