"""Run the dynshape benchmarks: ``python benchmarks/bench.py [--quick] [--json]`` (= ``dynshape bench``)."""

from __future__ import annotations

import sys

from dynshape.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["bench", *sys.argv[1:]]))
