"""The ``piezonav`` command.

Thin by design: each sub-module registers its sub-commands on the parser, parses, calls library
functions and prints. A :class:`ValueError` (bad input anywhere in the library) becomes one line on
stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys

from threadpoolctl import threadpool_limits

from piezonav.cli import agents as _agents
from piezonav.cli import deploy as _deploy
from piezonav.cli import harvest as _harvest
from piezonav.cli import nav as _nav
from piezonav.cli import reproduce as _reproduce
from piezonav.xla import configure_xla_cpu

# Each module exposes ``register(subparsers)``; later layers add theirs here.
_COMMAND_MODULES = [_harvest, _nav, _agents, _reproduce, _deploy]


class OneLineErrors(argparse.ArgumentParser):
    """argparse with its usage errors (unknown choice, missing or malformed argument) on one line, exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")

    def _get_values(self, action, arg_strings):
        # ``--steps=--``: argparse (3.11) drops the "--" and hands the option an empty list, past its type
        if action.option_strings and arg_strings == ["--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected a value, got '--'")
        return super()._get_values(action, arg_strings)


def _installed_version() -> str:
    """The installed distribution's version (its one source is ``piezonav.__version__``, read by the build)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("piezonav")
    except PackageNotFoundError:      # run from a source tree that was never installed
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrors(
        prog="piezonav",
        description="Energy-autonomous multirotor UAV research: harvesting FE model, navigation env, DRL.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_installed_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in _COMMAND_MODULES:
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_xla_cpu()      # before any command starts JAX (a command may add host devices to it)
    try:
        # The FE matrices are small (≤ a few hundred DOF): threaded BLAS costs more than it gains on them
        # (10× slower on 2 busy cores). JAX does not use this BLAS, so the limit is harmless there.
        with threadpool_limits(limits=1, user_api="blas"):
            return int(args.handler(args) or 0)
    except ValueError as exc:
        print(f"piezonav: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("piezonav: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
