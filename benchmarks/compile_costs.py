"""What each compiled function costs to compile: ``python benchmarks/compile_costs.py [N] -- reproduce ...``.

Runs ``dynshape <command>`` in a fresh process with numba's cache an empty temporary folder, with a
listener on numba's ``numba:compile`` events in it (and in the processes it forks), and prints the
top N functions (default 15) by exclusive compile time (a function's own compile, without the
callees it compiles meanwhile), with how many specialisations each got. Wall-clock times: on a
loaded machine they grow, the ranking holds.
"""

from __future__ import annotations

import collections
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

_CHILD = r"""
import json, os, sys, time
from numba.core import event
log, stack = os.environ["DYNSHAPE_COMPILE_LOG"], []
class Listener(event.Listener):
    def on_start(self, ev):
        stack.append([time.perf_counter(), 0.0])
    def on_end(self, ev):
        t0, child = stack.pop()
        dt = time.perf_counter() - t0
        if stack:
            stack[-1][1] += dt
        f = ev.data["dispatcher"].py_func
        with open(log, "a") as out:
            out.write(json.dumps({"pid": os.getpid(), "name": f"{f.__module__}.{f.__qualname__}",
                                  "seconds": dt - child, "args": str(ev.data["args"])}) + "\n")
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
        subprocess.run([sys.executable, "-c", _CHILD, *command], check=True, env=env,
                       stdout=subprocess.DEVNULL)
        events = [json.loads(line) for line in log.read_text().splitlines()]
    main_pid = min(e["pid"] for e in events)
    agg: dict[str, list] = collections.defaultdict(lambda: [0.0, set(), 0.0])
    for e in events:
        row = agg[e["name"]]
        row[0] += e["seconds"]
        row[1].add(e["args"])
        row[2] += e["seconds"] if e["pid"] == main_pid else 0.0
    total = sum(e["seconds"] for e in events)
    own = sum(e["seconds"] for e in events if e["pid"] == main_pid)
    print(f"dynshape {' '.join(command)}: {len(events)} compiles, {total:.1f} s in all, {own:.1f} s in the "
          f"main process ({len({e['pid'] for e in events})} processes)")
    print(f"{'seconds':>8} {'in main':>8} {'signatures':>10}  function")
    for name, (sec, sigs, in_main) in sorted(agg.items(), key=lambda kv: -kv[1][0])[:top]:
        print(f"{sec:8.2f} {in_main:8.2f} {len(sigs):10d}  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
