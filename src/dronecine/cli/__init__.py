"""Command-line interface: argument parsing and error reporting only, one module per command.

Every command is a thin layer over the Python API: its module (``dronecine.cli.<command>``) holds
its parser beside its handler, ``add_parser(sub)`` and ``run(args)``; :mod:`dronecine.cli.common`
what they share. Every :class:`DronecineError` (bad input, bad option) becomes one line on stderr
and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from types import ModuleType

from dronecine import __version__
from dronecine.cli import (
    bench,
    convert,
    evaluate,
    film,
    fly,
    identify,
    info,
    keygen,
    plan_offline,
    rehearsal_check,
    review,
    sitl,
    stream,
    stress,
    sweep,
)
from dronecine.cli.common import PROG, Parser
from dronecine.errors import DronecineError

EXIT_USAGE = 2
# the commands in the order --help lists them
COMMANDS: dict[str, ModuleType] = {
    "convert": convert, "evaluate": evaluate, "film": film, "info": info, "sweep": sweep, "stream": stream,
    "stress": stress, "fly": fly, "identify": identify, "keygen": keygen, "review": review,
    "plan-offline": plan_offline, "rehearsal-check": rehearsal_check, "sitl": sitl, "bench": bench,
}


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog=PROG, description="A drone that films people (mocap -> viewpoint -> plan -> fly -> frame).")
    p.add_argument("--version", action="version", version=f"dronecine {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMANDS.values():
        module.add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command].run(args)
    except DronecineError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


__all__ = ["COMMANDS", "EXIT_USAGE", "build_parser", "main"]
