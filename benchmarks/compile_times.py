"""Where a cold start's compile time goes: the CPU seconds of every numba compilation
(self and inclusive of the helpers it compiles, via ``numba:compile`` events) during one
CLI command, and each dispatcher's signatures (several = the same kernel compiled again).

Run it with an empty cache to see every compilation:

    NUMBA_CACHE_DIR=$(mktemp -d) PYTHONPATH=. python3 benchmarks/compile_times.py render steel-bar -o out/x.wav

Prints a table (CPU time, not wall: the machine is shared) and writes
``benchmarks/results/compile_times.json``. ``REISSNER_COMPILE_IR=3`` (an empty cache: a
loaded kernel keeps no IR) also prints, for the three costliest dispatchers, numba's pass
times (wall, inclusive of the callees compiled during typing) and the statements of the
typed IR by the function whose source they come from: every IR-inlined helper is copied
into its caller and typed again at each call site (docs/performance.md §7, "Session 10").
"""
from __future__ import annotations

import collections
import json
import os
import sys
import time
from pathlib import Path

from numba.core import event

HERE = Path(__file__).resolve().parent


class CompileTimes(event.Listener):
    """Self and inclusive CPU time and the signatures of every compiled dispatcher."""

    def __init__(self) -> None:
        self.stack: list[list[float]] = []
        self.incl = collections.defaultdict(float)
        self.self_s = collections.defaultdict(float)
        self.sigs = collections.defaultdict(list)

    def on_start(self, ev) -> None:
        self.stack.append([time.process_time(), 0.0])

    def on_end(self, ev) -> None:
        t0, inner = self.stack.pop()
        dt = time.process_time() - t0
        if self.stack:
            self.stack[-1][1] += dt
        f = ev.data["dispatcher"].py_func
        self.record(f"{f.__module__}.{f.__qualname__}", str(ev.data["args"]), dt - inner, dt)

    def record(self, name: str, signature: str, self_cpu_s: float, incl_cpu_s: float) -> None:
        """One compilation (a subclass may keep it otherwise)."""
        self.incl[name] += incl_cpu_s
        self.self_s[name] += self_cpu_s
        self.sigs[name].append(signature)


def main() -> int:
    times = CompileTimes()
    event.register("numba:compile", times)
    from reissner_audio.cli.main import main as cli

    c0, w0 = time.process_time(), time.perf_counter()
    rc = cli(sys.argv[1:])
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    rows = sorted(times.self_s, key=lambda n: -times.self_s[n])
    print(f"{'self s':>7} {'incl s':>7} {'sigs':>4}  dispatcher")
    for n in rows:
        print(f"{times.self_s[n]:7.2f} {times.incl[n]:7.2f} {len(times.sigs[n]):4d}  {n}")
    total = sum(times.self_s.values())
    print(f"compile {total:.2f} CPU s of {cpu:.2f} CPU s ({wall:.2f} s wall); load average {os.getloadavg()}")
    (HERE / "results").mkdir(exist_ok=True)
    record = {
        "command": " ".join(sys.argv), "load_average": os.getloadavg(), "cpu_s": cpu, "wall_s": wall,
        "compile_cpu_s": total,
        "dispatchers": {n: {"self_cpu_s": times.self_s[n], "incl_cpu_s": times.incl[n], "signatures": times.sigs[n]} for n in rows},
    }  # fmt: skip
    (HERE / "results" / "compile_times.json").write_text(json.dumps(record, indent=2))
    print_ir(times, int(os.environ.get("REISSNER_COMPILE_IR", "0")))
    return rc


def print_ir(times: CompileTimes, top: int) -> None:
    """Pass times and typed-IR statements by source function of the ``top`` costliest dispatchers."""
    import inspect

    from numba.core.registry import CPUDispatcher

    dispatchers = {f"{f.py_func.__module__}.{f.py_func.__qualname__}": f
                   for m in list(sys.modules.values()) if getattr(m, "__name__", "").startswith("reissner_audio")
                   for f in vars(m).values() if isinstance(f, CPUDispatcher)}  # fmt: skip
    spans = collections.defaultdict(list)  # file -> (first line, last line, name) of every dispatcher's source
    for name, f in dispatchers.items():
        lines, start = inspect.getsourcelines(f.py_func)
        spans[f.py_func.__code__.co_filename].append((start, start + len(lines), name.rsplit(".", 1)[-1]))

    def owner(loc) -> str:
        return next((n for a, b, n in spans.get(loc.filename, ()) if a <= loc.line < b), f"{Path(loc.filename).name}:{loc.line}")

    for name in sorted(times.incl, key=lambda n: -times.incl[n])[:top]:
        f = dispatchers.get(name)
        for sig in (f.signatures if f is not None else ()):
            cres = f.overloads[sig]
            if cres.type_annotation is None:
                continue
            passes = collections.Counter()
            for pipeline in cres.metadata.get("pipeline_times", {}).values():
                for p, t in pipeline.items():
                    passes[p.split("_", 1)[-1]] += t.run
            stmts = collections.Counter(owner(st.loc) for blk in cres.type_annotation.blocks.values() for st in blk.body)
            print(f"\n{name}: {sum(stmts.values())} typed statements; passes (wall s) "
                  + ", ".join(f"{p} {t:.2f}" for p, t in passes.most_common(5)))  # fmt: skip
            for n, c in stmts.most_common(12):
                print(f"  {c:6d}  {n}")


if __name__ == "__main__":
    sys.exit(main())
