"""The ``breakups`` command line: one subcommand per job.

Each subcommand lives next to the code it drives, in a module that exposes
``register(subparsers)``; that function adds the subcommand's parser and sets
``func`` (called with the parsed arguments, returning an exit code).  Those
modules import their heavy dependencies (numba, rebound, h5py) inside ``func``
so that ``breakups --help`` stays fast.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from breakups import __version__

#: Modules that register subcommands, in the order they appear in ``--help``.
COMMAND_MODULES = (
    "fits.cli",
    "sph.cli.run_sph",
    "sph.cli.impact",
    "sph.cli.sweep",
    "collisional.cli",
    "collisional.invert_cli",
)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line, pointing at ``--help``."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="breakups",
        description="Asteroid breakups: SPH/N-body impacts, parametric relations "
        "and collisional models (after Sevecek et al. 2017).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(title="subcommands", dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    from breakups.threading_layer import prefer_openmp

    prefer_openmp()
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    def one_line(message, category, filename, lineno, file=None, line=None):
        print(f"breakups {args.command}: warning: {message}", file=sys.stderr)

    try:
        with warnings.catch_warnings():
            warnings.showwarning = one_line
            return int(args.func(args) or 0)
    except BrokenPipeError:  # output piped into head & co.
        return 0
    except (ValueError, OSError) as exc:  # bad input, a file that cannot be read or written
        print(f"breakups {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
