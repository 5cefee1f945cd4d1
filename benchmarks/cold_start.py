"""The first run after an install: ``python benchmarks/cold_start.py [--pairs N] [--top N] [--src A,B]
[--log DIR] [-- reproduce ...]``.

Runs ``dynshape <command>`` (default: ``reproduce`` on its defaults, what ``dynshape bench``'s
``cold_start_seconds`` times) in a fresh process with numba's cache a new empty folder each time,
for each source tree of ``--src`` in turn (``PYTHONPATH``; default: this checkout's ``src``),
alternating the trees ``--pairs`` times, with a listener on numba's ``numba:compile`` events in the
process and in those it forks. Prints each run's wall time, the load average, and for each tree's
first run the top functions by exclusive compile CPU time (a function's own compile, without the
callees compiled meanwhile), with how many signatures each was compiled for and where (``main``:
the command's process, ``ahead``: the compile-ahead process), and when each process was busy
compiling. ``--log DIR`` keeps the raw events (one JSON line per compile) there.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_CHILD = r"""
import json, os, sys, time
from numba.core import event
log, stack, t_start = os.environ["DYNSHAPE_COMPILE_LOG"], [], float(os.environ["DYNSHAPE_T0"])
class Listener(event.Listener):
    def on_start(self, ev):
        stack.append([time.perf_counter(), time.thread_time(), 0.0, 0.0, time.time()])
    def on_end(self, ev):
        t0, c0, child, child_cpu, w0 = stack.pop()
        dt, dc = time.perf_counter() - t0, time.thread_time() - c0
        if stack:
            stack[-1][2] += dt
            stack[-1][3] += dc
        f = ev.data["dispatcher"].py_func
        with open(log, "a") as out:
            out.write(json.dumps({"pid": os.getpid(), "name": f"{f.__module__}.{f.__qualname__}",
                                  "seconds": dt - child, "cpu": dc - child_cpu, "depth": len(stack),
                                  "start": w0 - t_start, "end": time.time() - t_start,
                                  "args": str(ev.data["args"])}) + "\n")
event.register("numba:compile", Listener())
from dynshape.cli import main
raise SystemExit(main(sys.argv[1:]))
"""


def run_once(src: str, command: list[str], log: Path) -> float:
    """Wall time [s] of ``dynshape command`` from ``src`` with an empty numba cache; events to ``log``."""
    folder = Path(tempfile.mkdtemp(prefix="dynshape-cold-"))
    try:
        cmd = list(command)
        if cmd[0] == "reproduce" and "--out" not in cmd:
            cmd += ["--out", str(folder / "report"), "--quiet"]
        start = time.time()
        env = dict(os.environ, PYTHONPATH=src, NUMBA_CACHE_DIR=str(folder / "numba-cache"),
                   DYNSHAPE_COMPILE_LOG=str(log), DYNSHAPE_T0=repr(start), MPLBACKEND="Agg")
        subprocess.run([sys.executable, "-c", _CHILD, *cmd], check=True, env=env, stdout=subprocess.DEVNULL)
        return time.time() - start
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def table(log: Path, top: int) -> str:
    """The compile table of one run's events."""
    events = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    if not events:
        return "  (no compiles)"
    main_pid = min(e["pid"] for e in events)
    agg: dict[str, list] = collections.defaultdict(lambda: [0.0, 0.0, set(), 0.0])
    for e in events:
        row = agg[e["name"]]
        row[0] += e["cpu"]
        row[1] += e["seconds"]
        row[2].add(e["args"])
        row[3] += e["cpu"] if e["pid"] == main_pid else 0.0
    lines = []
    for pid in sorted({e["pid"] for e in events}):
        mine = [e for e in events if e["pid"] == pid]
        outer = [e for e in mine if e["depth"] == 0]
        lines.append(f"  {'main ' if pid == main_pid else 'ahead'} pid {pid}: {len(mine)} compiles, "
                     f"{sum(e['cpu'] for e in mine):.1f} CPU-s, busy "
                     f"{min(e['start'] for e in outer):.1f}-{max(e['end'] for e in outer):.1f} s "
                     f"({sum(e['end'] - e['start'] for e in outer):.1f} s wall in compiles)")
    lines.append(f"  {'CPU-s':>7} {'wall s':>7} {'main':>6} {'ahead':>6} {'sigs':>5}  function")
    for name, (cpu, wall, sigs, in_main) in sorted(agg.items(), key=lambda kv: -kv[1][0])[:top]:
        lines.append(f"  {cpu:7.2f} {wall:7.2f} {in_main:6.2f} {cpu - in_main:6.2f} {len(sigs):5d}  {name}")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    own = argv[:argv.index("--")] if "--" in argv else argv
    command = argv[argv.index("--") + 1:] if "--" in argv else ["reproduce"]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=1)
    parser.add_argument("--top", type=int, default=15)
    parser.add_argument("--src", default=str(Path(__file__).resolve().parents[1] / "src"))
    parser.add_argument("--log", default=None)
    args = parser.parse_args(own)
    trees = args.src.split(",")
    keep = Path(args.log) if args.log else Path(tempfile.mkdtemp(prefix="dynshape-cold-log-"))
    keep.mkdir(parents=True, exist_ok=True)
    walls: dict[str, list[float]] = {t: [] for t in trees}
    for i in range(args.pairs):
        for k, src in enumerate(trees):
            log = keep / f"events-{k}-{i}.jsonl"
            log.unlink(missing_ok=True)
            wall = run_once(src, command, log)
            walls[src].append(wall)
            print(f"[{i}] {src}: {wall:.1f} s wall (load {os.getloadavg()[0]:.2f})", flush=True)
            if i == 0:
                print(table(log, args.top), flush=True)
    for src, w in walls.items():
        print(f"{src}: {' '.join(f'{x:.1f}' for x in w)} s; median {sorted(w)[len(w) // 2]:.1f}")
    if not args.log:
        shutil.rmtree(keep, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
