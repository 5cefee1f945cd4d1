"""Compare two ``summary.json`` files of ``dynshape reproduce`` (or ``study``) on every leaf but the
timings (``seconds.*``): the check that a change moved no number.

    python3 benchmarks/compare_summaries.py NEW/summary.json BASE/summary.json

Prints each differing leaf (at most 40) and the count; exits 1 when any differs.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from typing import Any


def leaves(value: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    """Every leaf of a JSON value with its dotted path (list items as ``[i]``)."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield from leaves(item, f"{path}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from leaves(item, f"{path}[{i}]")
    else:
        yield path, value


def untimed(path: str) -> dict[str, Any]:
    with open(path, encoding="utf-8") as f:
        return {k: v for k, v in leaves(json.load(f)) if not k.startswith(".seconds")}


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    new, base = untimed(argv[0]), untimed(argv[1])
    missing = "<missing>"
    differ = [k for k in sorted(new.keys() | base.keys()) if new.get(k, missing) != base.get(k, missing)]
    for k in differ[:40]:
        print(f"{k}: base {base.get(k, missing)!r}, new {new.get(k, missing)!r}")
    print(f"{len(base)} non-timing leaves in base, {len(new)} in new, {len(differ)} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
