#!/usr/bin/env python3
"""The benchmark system in Ecos (ecospy's `ecos` command), from the SSP archive as shipped (for `marths bench`,
peers).

    ecos simulate --path SSP --stepSize 0.0009765625 --stopTime T --parameterSet default [--noCsv]

as docs/third-party.md runs it (Ecos steps the instances on its default threads, couples them with its
fixed-step algorithm and, without --noCsv, writes every variable of every instance at every point to
<ssp stem>.csv, in a temporary folder here). T = (WARMUP + BLOCKS x BLOCK_POINTS) / 1024 s.

Ecos times itself: from "Simulation commencing" (after the instances are loaded and initialised) it prints
its wall clock at every 10 % of the run ("simulated S s in W s", milliseconds). The blocks here are those ten
intervals: an interval's wall time over its points (its simulated time over the step). The first interval is
the warm-up and is left out, so BLOCKS and BLOCK_POINTS only set T. Resolution: 1 ms per interval.

With the CSV, the outputs of the last row that do not depend directly on a connected input (Ecos reads its
values after setting the point's inputs; docs/third-party.md) are compared by `marths bench` with the Rust
master's Jacobi run to the 6 decimals Ecos prints. Without the CSV Ecos gives no values.

Usage: .venv/bin/python scripts/bench_ecos.py [--ssp dist/benchmark.ssp] [--blocks 10]
       [--block-points 1024] [--warmup 16] [--no-csv]
"""
from __future__ import annotations

import csv
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import marths_peers.common as bc

PROGRESS = re.compile(r"complete, simulated ([0-9.]+)s in ([0-9.]+)s")
STEP_ARG = "0.0009765625"  # 1/1024 s, exact in decimal and in binary


def main() -> int:
    args = bc.parse_args(__doc__.splitlines()[0], lambda ap: ap.add_argument(
        "--no-csv", action="store_true", help="run with --noCsv (no result file)"))
    import ecospy

    ecos = Path(ecospy.__file__).parent / "binaries" / "ecos"
    if not os.access(ecos, os.X_OK):
        print(f"{ecos} is not executable: scripts/setup.sh makes it so (the wheel ships it 0644)", file=sys.stderr)
        return 1
    points = args.warmup + args.blocks * args.block_points
    stop_s = points * bc.DT
    cmd = [str(ecos), "simulate", "--path", str(Path(args.ssp).resolve()), "--stepSize", STEP_ARG,
           "--stopTime", repr(stop_s), "--parameterSet", "default"]
    if args.no_csv:
        cmd.append("--noCsv")
    work = Path(tempfile.mkdtemp(prefix="bench_ecos_"))
    try:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=work, timeout=1800)
        wall_s = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        log = proc.stdout + proc.stderr
        if proc.returncode != 0:
            print(f"{' '.join(cmd)} exited with {proc.returncode}:\n{log[-2000:]}", file=sys.stderr)
            return 1
        marks = [(0.0, 0.0)] + [(float(s), float(w)) for s, w in PROGRESS.findall(log)]
        # Ten intervals end at 10 %, ..., ~100 %; the "100 %" line repeats the last one with the remainder.
        intervals = [(s1 - s0, w1 - w0) for (s0, w0), (s1, w1) in zip(marks, marks[1:]) if s1 - s0 > 0.01 * stop_s]
        if len(intervals) < 3:
            print(f"ecos printed {len(marks) - 1} progress lines, expected 10:\n{log[-2000:]}", file=sys.stderr)
            return 1
        timed = intervals[1:]
        block_points = [round(s / bc.DT) for s, _ in timed]
        block_ns = [w * 1e9 for _, w in timed]
        final, not_compared = {}, {}
        if not args.no_csv:
            final, not_compared = last_row(work / f"{Path(args.ssp).stem}.csv", points, bc.real_outputs(args.ssp))
            if final is None:
                return 1
    finally:
        shutil.rmtree(work, ignore_errors=True)
    timer = bc.Timer()
    timer.wall_s = sum(w for _, w in timed)
    timer.cpu_s = None
    from importlib.metadata import version

    tool = f"Ecos {ecos_version(ecos)} (ecospy {version('ecospy')})"
    extra = {"process_wall_s": wall_s,
             "process_cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
             "final_decimals": 6, "command": " ".join(cmd[1:])}
    peer = "ecos" if args.no_csv else "ecos-csv"
    return bc.emit(peer, tool, args, block_points, block_ns, None, timer, points, final, not_compared, extra)


def ecos_version(ecos: Path) -> str:
    out = subprocess.run([str(ecos), "--version"], capture_output=True, text=True, timeout=60)
    return out.stdout.strip().lstrip("v") or "?"


def last_row(path: Path, points: int, outputs: dict):
    """{instance.variable: value} of the CSV's last row: the Real outputs, less the direct-feedthrough ones."""
    with open(path) as f:
        reader = csv.reader(f, skipinitialspace=True)
        header = [h.strip() for h in next(reader)]
        row = None
        rows = 0
        for row in reader:
            rows += 1
    if row is None or rows != points + 1 or int(row[0]) != points:
        print(f"{path}: {rows} rows ending at iteration {row and row[0]}, expected {points + 1}", file=sys.stderr)
        return None, None
    final, not_compared = {}, {}
    for name, text in zip(header, row):
        if not name.endswith("[REAL]") or "::" not in name:
            continue
        inst, var = name[:-len("[REAL]")].split("::", 1)
        key = f"{inst}.{var}"
        names, feedthrough = outputs.get(inst, ((), set()))
        if var not in names:
            continue
        if var in feedthrough:
            not_compared[key] = "Ecos reads it after setting the point's inputs (direct feedthrough)"
        else:
            final[key] = float(text)
    return final, not_compared


if __name__ == "__main__":
    sys.exit(main())
