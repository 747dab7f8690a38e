"""ergorl: physics-constrained, individualised RL for ergonomic task-motion correction.

The study itself runs as a Snakemake workflow (`snakemake --cores 2 all`, see README.md); this
command holds the tools around it.

subcommands:
  data inspect PATH...   summarise AMASS .npz, BABEL .json, and the workflow's clip and
                         reference .npz files; exits 1 if any path failed
"""

from __future__ import annotations

import argparse
import logging
import sys

from ergorl import __version__
from ergorl.errors import ErgoRLError


def _inspect(args: argparse.Namespace) -> int:
    """Summarise every path; report each failure and exit 1 at the end if any failed."""
    from ergorl.data.inspect import summarize

    failed = 0
    for i, path in enumerate(args.paths):
        try:
            text = summarize(path)
        except ErgoRLError as exc:
            print(f"ergorl: error: {exc}", file=sys.stderr)
            failed += 1
            continue
        print(("\n" if i else "") + text)
    if failed and len(args.paths) > 1:
        print(f"ergorl: {failed} of {len(args.paths)} paths failed", file=sys.stderr)
    return 1 if failed else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ergorl", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"ergorl {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    commands = parser.add_subparsers(dest="command", required=True)
    data = commands.add_parser("data", help="data-layer tools (inspect)",
                               description="Tools for the data ErgoRL reads and writes.")
    data_commands = data.add_subparsers(dest="data_command", required=True)
    inspect = data_commands.add_parser(
        "inspect", help="summarise AMASS/BABEL files and the workflow's clip/reference .npz files",
        description="Summarise each PATH: an AMASS .npz (SMPL+H or SMPL-X), a BABEL .json, or a clip "
                    "(results/clips/data) or reference (results/retarget/data) .npz. Every path is reported; "
                    "the exit status is 1 if any failed.")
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
