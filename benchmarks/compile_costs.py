"""What each compiled function costs to compile: ``python benchmarks/compile_costs.py [N] -- reproduce ...``.

Runs ``dynshape <command>`` in a fresh process with numba's cache an empty temporary folder, with a
listener on numba's ``numba:compile`` events in it (and in the processes it forks), and prints the
top N functions (default 15) by exclusive compile time (a function's own compile, without the
callees it compiles meanwhile), with how many specialisations each got. Both the compiling
thread's CPU time (what the compile costs, whatever else runs on the machine: the ranking is by
it) and the wall time (which grows with the machine's load) are shown.
"""

from __future__ import annotations

import collections
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_CHILD = r"""
import json, os, sys, time
from numba.core import event
log, stack = os.environ["DYNSHAPE_COMPILE_LOG"], []
class Listener(event.Listener):
    def on_start(self, ev):
        stack.append([time.perf_counter(), time.thread_time(), 0.0, 0.0])
    def on_end(self, ev):
        t0, c0, child, child_cpu = stack.pop()
        dt, dc = time.perf_counter() - t0, time.thread_time() - c0
        if stack:
            stack[-1][2] += dt
            stack[-1][3] += dc
        f = ev.data["dispatcher"].py_func
        with open(log, "a") as out:
            out.write(json.dumps({"pid": os.getpid(), "name": f"{f.__module__}.{f.__qualname__}",
                                  "seconds": dt - child, "cpu": dc - child_cpu,
                                  "args": str(ev.data["args"])}) + "\n")
event.register("numba:compile", Listener())
from dynshape.cli import main
raise SystemExit(main(sys.argv[1:]))
"""


def main(argv: list[str]) -> int:
    top = int(argv[0]) if argv and argv[0].isdigit() else 15
    command = argv[argv.index("--") + 1:] if "--" in argv else ["reproduce", "--quiet", "--force"]
    with tempfile.TemporaryDirectory(prefix="dynshape-compile-") as tmp:
        log = Path(tmp) / "events.jsonl"
        if command[0] == "reproduce" and "--out" not in command:
            command += ["--out", str(Path(tmp) / "report")]
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "cache"), DYNSHAPE_COMPILE_LOG=str(log))
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", _CHILD, *command], check=True, env=env,
                       stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - start
        events = [json.loads(line) for line in log.read_text().splitlines()]
    main_pid = min(e["pid"] for e in events)
    agg: dict[str, list] = collections.defaultdict(lambda: [0.0, 0.0, set(), 0.0])
    for e in events:
        row = agg[e["name"]]
        row[0] += e["cpu"]
        row[1] += e["seconds"]
        row[2].add(e["args"])
        row[3] += e["cpu"] if e["pid"] == main_pid else 0.0
    cpu = sum(e["cpu"] for e in events)
    own = sum(e["cpu"] for e in events if e["pid"] == main_pid)
    print(f"dynshape {' '.join(command)}: {wall:.1f} s wall (load {os.getloadavg()[0]:.2f}); "
          f"{len(events)} compiles, {cpu:.1f} CPU-s in all ({sum(e['seconds'] for e in events):.1f} s "
          f"wall), {own:.1f} CPU-s in the main process ({len({e['pid'] for e in events})} processes)")
    print(f"{'CPU-s':>7} {'wall s':>7} {'in main':>7} {'signatures':>10}  function")
    for name, (sec, wall_s, sigs, in_main) in sorted(agg.items(), key=lambda kv: -kv[1][0])[:top]:
        print(f"{sec:7.2f} {wall_s:7.2f} {in_main:7.2f} {len(sigs):10d}  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
