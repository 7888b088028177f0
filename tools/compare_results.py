"""Compare two result JSON files of ``dronecine evaluate`` value by value.

    python tools/compare_results.py BEFORE.json AFTER.json [--tolerance 0]

    python tools/compare_results.py BEFORE.json AFTER.json --clips 05_   # only those clip rows

Walks the pooled rows (``methods``), every clip row (``clips``, matched by clip and method) and
the couples table (``couples``: its pooled rows and every take's), and compares every number
(exactly by default). Prints how many values were compared, how many differ and the largest
differences; exits 1 if any value differs beyond the tolerance, or the two files do not hold the
same rows. ``config`` is not compared (a refactoring may add settings).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def numbers(value: Any, path: str = "") -> Iterator[tuple[str, float]]:
    """Every number under ``value`` with its path (``a.b[3]``); booleans count as numbers."""
    if isinstance(value, dict):
        for k in sorted(value):
            yield from numbers(value[k], f"{path}.{k}" if path else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from numbers(v, f"{path}[{i}]")
    elif isinstance(value, bool | int | float):
        yield path, float(value)
    elif value is None:
        yield path, math.nan


def rows(result: dict, clips: str | None = None) -> dict[str, Any]:
    """The rows to compare; with ``clips`` (a name prefix) only the clip rows whose clip starts with it."""
    out: dict[str, Any] = {} if clips else {f"methods.{m}": row for m, row in result.get("methods", {}).items()}
    for row in result.get("clips", []):
        if clips and not str(row["clip"]).startswith(clips):
            continue
        out[f"clips.{row['clip']}.{row['method']}"] = {k: v for k, v in row.items() if k not in ("clip", "method",
                                                                                                   "source")}
    if "offline_limit" in result and not clips:
        out["offline_limit"] = result["offline_limit"]
    couples = result.get("couples", {})  # the couples table: pooled rows, every take's, its offline limit
    if not clips:
        out.update({f"couples.methods.{m}": row for m, row in couples.get("methods", {}).items()})
        if "offline_limit" in couples:
            out["couples.offline_limit"] = couples["offline_limit"]
    for row in couples.get("takes", []):
        if clips and not str(row["clip"]).startswith(clips):
            continue
        out[f"couples.takes.{row['clip']}.{row['method']}"] = {k: v for k, v in row.items()
                                                              if k not in ("clip", "method", "source", "couple")}
    return out


def compare(before: dict, after: dict, tolerance: float = 0.0,
            clips: str | None = None) -> tuple[int, list[tuple[str, float, float]], list[str]]:
    """(values compared, the values that differ, the rows only one side has)."""
    a, b = rows(before, clips), rows(after, clips)
    missing = sorted(set(a) ^ set(b))
    compared = 0
    differ: list[tuple[str, float, float]] = []
    for key in sorted(set(a) & set(b)):
        va, vb = dict(numbers(a[key], key)), dict(numbers(b[key], key))
        missing += sorted(set(va) ^ set(vb))
        for path in sorted(set(va) & set(vb)):
            x, y = va[path], vb[path]
            compared += 1
            same = (math.isnan(x) and math.isnan(y)) or abs(x - y) <= tolerance
            if not same:
                differ.append((path, x, y))
    return compared, differ, missing


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("before")
    p.add_argument("after")
    p.add_argument("--tolerance", type=float, default=0.0, help="largest absolute difference that counts as equal")
    p.add_argument("--clips", metavar="PREFIX", help="only the clip rows whose clip name starts with PREFIX")
    args = p.parse_args(argv)
    before = json.loads(Path(args.before).read_text())
    after = json.loads(Path(args.after).read_text())
    compared, differ, missing = compare(before, after, args.tolerance, args.clips)
    print(f"{args.before} vs {args.after}: {compared} values compared, {len(differ)} differ"
          f" (tolerance {args.tolerance:g}), {len(missing)} only on one side")
    for path, x, y in sorted(differ, key=lambda d: -abs(d[1] - d[2]))[:10]:
        print(f"  {path}: {x!r} -> {y!r}")
    for path in missing[:10]:
        print(f"  only on one side: {path}")
    return 1 if differ or missing else 0


if __name__ == "__main__":
    sys.exit(main())
