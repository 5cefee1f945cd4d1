"""Warm ``dynshape reproduce`` wall and CPU time, two source trees alternated, with the sections' seconds.

    python3 benchmarks/reproduce_sections.py --pairs 3 --before /work/main/src --after src [-- ARGS...]

Each run is ``python3 -m dynshape.cli reproduce --out TMP --force --quiet ARGS`` with ``PYTHONPATH`` set
to the tree (``MPLBACKEND=Agg``), after one unmeasured warm-up run of each tree (numba's cache beside each
tree's source). Per run: the wall time, the CPU time of the whole process tree (user + system, every
worker and helper process it waited for), the load average before it, the cores used (CPU / wall), the
study's ``seconds`` keys of ``summary.json`` and what of the wall is in none of them (start-up, imports,
the report's figures and animation, writing). The medians of each tree are printed last; ``--json``
writes every run to a file. Alternate, never compare runs made at different times: the host's speed
drifts.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_once(src: str, extra: list[str], keep: Path | None = None) -> dict[str, object]:
    """One reproduce with ``src`` on the path: wall, CPU of the tree, load, the seconds keys; with
    ``keep``, its ``summary.json`` copied there."""
    with tempfile.TemporaryDirectory(prefix="reproduce-bench-") as tmp:
        out = Path(tmp) / "report"
        env = dict(os.environ, PYTHONPATH=src, MPLBACKEND="Agg")
        cmd = [sys.executable, "-m", "dynshape.cli", "reproduce", "--out", str(out), "--force", "--quiet",
               *extra]
        load = os.getloadavg()[0]
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)
        err = proc.stderr.read() if proc.stderr is not None else ""
        if proc.returncode != 0:
            raise SystemExit(f"reproduce failed ({proc.returncode}) with {src}: {err.strip()}")
        text = (out / "summary.json").read_text()
        if keep is not None:
            keep.write_text(text)
        seconds = json.loads(text)["seconds"]
    cpu = usage.ru_utime + usage.ru_stime
    return {"src": src, "wall": wall, "cpu": cpu, "cores": cpu / wall, "load": load, "seconds": seconds,
            "outside_keys": wall - sum(seconds.values())}


def main(argv: list[str] | None = None) -> int:
    args_in = sys.argv[1:] if argv is None else argv
    extra: list[str] = []
    if "--" in args_in:
        cut = args_in.index("--")
        args_in, extra = args_in[:cut], args_in[cut + 1:]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", type=int, default=3, help="before/after pairs (default 3)")
    p.add_argument("--before", required=True, help="the source tree measured first in each pair")
    p.add_argument("--after", required=True, help="the source tree measured second")
    p.add_argument("--json", help="write every run to this file")
    p.add_argument("--no-warm-up", action="store_true", help="skip the unmeasured first run of each tree")
    p.add_argument("--keep", help="a folder to keep each run's summary.json in (<tree>-<pair>.json)")
    args = p.parse_args(args_in)
    trees = {"before": str(Path(args.before).resolve()), "after": str(Path(args.after).resolve())}
    if args.keep is not None:
        Path(args.keep).mkdir(parents=True, exist_ok=True)
    if not args.no_warm_up:
        for src in trees.values():
            run_once(src, extra)
    runs: list[dict[str, object]] = []
    for i in range(args.pairs):
        for label, src in (trees.items() if i % 2 == 0 else reversed(trees.items())):
            keep = None if args.keep is None else Path(args.keep) / f"{label}-{i}.json"
            run = run_once(src, extra, keep) | {"tree": label, "pair": i}
            runs.append(run)
            keys = run["seconds"]
            big = ", ".join(f"{k} {v:.1f}" for k, v in sorted(keys.items(), key=lambda kv: -kv[1])[:5])
            print(f"pair {i} {label:6s} wall {run['wall']:6.1f} s  cpu {run['cpu']:6.1f} s  "
                  f"cores {run['cores']:.2f}  load {run['load']:.2f}  outside keys {run['outside_keys']:5.1f}"
                  f"  ({big})", flush=True)
    for label in trees:
        mine = [r for r in runs if r["tree"] == label]
        med = {k: statistics.median(float(r[k]) for r in mine) for k in ("wall", "cpu", "cores", "load")}
        print(f"median {label:6s} wall {med['wall']:.1f} s  cpu {med['cpu']:.1f} s  "
              f"cores {med['cores']:.2f}  load {med['load']:.2f}  ({trees[label]})")
    if args.json:
        Path(args.json).write_text(json.dumps(runs, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
