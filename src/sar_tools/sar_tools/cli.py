"""``sar-uav``: the umbrella command. Each subcommand lives in its own ``cmd_<name>`` module.

A subcommand module exposes ``register(subparsers) -> argparse.ArgumentParser`` and sets
``func`` on its parser; ``func(args) -> int`` returns the exit code. User errors raise
``ConfigError`` (or ``UserError``) and are shown as one line on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from sar_core.errors import ConfigError

COMMANDS = ("world", "link", "train", "mission", "search", "replay", "bench")


class UserError(Exception):
    """A mistake of the caller (missing file, impossible request), shown without traceback."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sar-uav",
        description="Connectivity-aware path planning for search-and-rescue UAVs.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"sar_tools.cmd_{name}").register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ConfigError, UserError, FileNotFoundError, PermissionError) as error:
        print(f"sar-uav {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sar-uav {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    # As `python -m sar_tools.cli` this module is __main__, and its UserError is not the one the
    # subcommands raise (they import sar_tools.cli): run the importable module's main.
    from sar_tools.cli import main as importable_main

    sys.exit(importable_main())
