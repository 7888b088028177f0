"""``dronecine keygen``: write a new shared key file (readable by its owner only) for signed
skeleton streams and MAVLink 2 signing (its options, then what it does)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    sp = sub.add_parser("keygen", help="write a new shared key file (readable by its owner only) for signed "
                                       "skeleton streams and MAVLink 2 signing")
    sp.add_argument("file", metavar="FILE", help="the key file to create (never overwritten)")


def run(args: argparse.Namespace) -> int:
    from dronecine.auth import generate_key

    generate_key(args.file)
    print(f"wrote {args.file}: a 256-bit key, readable by its owner only; give it to stream --key and "
          f"fly --skeleton-key (or --mavlink-key)")
    return 0
