"""Command-line entry point ``ergorl``."""

from __future__ import annotations

import argparse
import logging
import sys

from ergorl import __version__
from ergorl.errors import ErgoRLError


def _inspect(args: argparse.Namespace) -> int:
    from ergorl.data.inspect import summarize

    for path in args.paths:
        print(summarize(path))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ergorl", description=__doc__)
    parser.add_argument("--version", action="version", version=f"ergorl {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    commands = parser.add_subparsers(dest="command", required=True)
    data = commands.add_parser("data", help="data-layer tools").add_subparsers(dest="data_command", required=True)
    inspect = data.add_parser("inspect", help="summarise an AMASS .npz or a BABEL .json")
    inspect.add_argument("paths", nargs="+", metavar="PATH")
    inspect.set_defaults(func=_inspect)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except ErgoRLError as exc:
        print(f"ergorl: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
