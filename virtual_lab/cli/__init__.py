"""``virtual-lab``: a thin command line over the library's public API.

Each subcommand module of this package exposes ``add_parser(subparsers)``, which adds its
parser and sets ``handler=callable(args) -> int`` on it; :data:`COMMAND_MODULES` names them
(imported when the parser is built, so they keep their heavy imports inside their handlers).
Bad input gives one line on stderr, ``virtual-lab: error: <option> = <value> is invalid:
allowed <range>``, and exit status 2; genuine bugs are not caught.  Nothing in the package
imports the command line.
"""

from __future__ import annotations

import gc
import importlib
import os
import sys
from typing import Callable, Iterable

from ..version import __version__
from ..errors import VirtualLabError
from .common import PROG, _Parser

#: Modules that add subcommands (each exposes ``add_parser(subparsers)``), in help order.
COMMAND_MODULES: tuple[str, ...] = (
    "specimen", "demo", "rig", "protocols", "reduction", "report", "studies", "packing",
)


# --------------------------------------------------------------------------- parser, main
#: the commands' descriptions (argparse reflows them)
COMMAND_DESCRIPTION = """\
A virtual 1966 TTI repetitive triaxial laboratory (TTI Research Report 99-1)."""


def command_adders() -> Iterable[Callable]:
    """The registry: the ``add_parser`` of each of ``COMMAND_MODULES``."""
    for name in COMMAND_MODULES:
        yield importlib.import_module(f"{__name__}.{name}").add_parser


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description=COMMAND_DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in command_adders():
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (2 for bad input, with one line on stderr).

    Called without ``argv`` (the ``virtual-lab`` script, ``python -m virtual_lab``: the process
    ends next), it freezes the garbage collector's objects before returning: the interpreter's
    last collection at exit would otherwise walk every object numba, LLVM and pandas made, 0.3 to
    0.6 s of CPU after the command is done (issue 11, start-up); frozen objects are skipped, and
    atexit handlers, buffered files and everything else still close as usual."""
    status = _run(argv)
    if argv is None:
        gc.freeze()
    return status


def _run(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help, --version (0) or a usage error (2)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        return int(args.handler(args))
    except VirtualLabError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"{PROG}: interrupted (files written so far are complete and readable)\n")
        return 130
    except BrokenPipeError:
        return _reader_gone()


def _reader_gone() -> int:
    """The reader of standard output went away (``virtual-lab curve ... | head -1``): stop
    quietly, as a program killed by SIGPIPE would (exit status 128 + 13), and point the
    descriptor at /dev/null so that the interpreter's final flush cannot complain."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout is not a real file (in-process callers)
        pass
    return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
