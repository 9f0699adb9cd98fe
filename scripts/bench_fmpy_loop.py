#!/usr/bin/env python3
"""Per-step cost of the benchmark system coupled in Python over fmpy (for `marths bench`, part (f)).

Drives the FMUs of an SSP archive (default dist/benchmark.ssp) with tests/python/oracle_master.py's
PyMaster (fmpy.fmi2.FMU2Slave, the same coupling as the Rust master: Gauss-Seidel, 4 instances), with
the CLI's default run settings (RCHP, nominal plant, noise on) and the given record, and times every
communication point (PyMaster.step(): set inputs, fmi2DoStep x 4, output propagation) with
time.perf_counter_ns(), from the first step, as the Rust bench times System::step. Recording the
outputs is not timed (nor is it in the Rust measurement).

Prints one JSON object on stdout:
  {"steps", "min_s", "mean_s", "median_s", "p99_s", "p999_s", "max_s", "calls_per_step",
   "getreal_call_median_s", "python", "fmpy", "numpy"}
After the timed loop it counts the FMI calls of one more step and times 20 000 getReal calls on the
controller's 4 outputs (the importer's cost per call).

Usage: .venv/bin/python scripts/bench_fmpy_loop.py [--ssp dist/benchmark.ssp] [--record el-centro]
       [--steps N | --duration S]
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))

import fmpy  # noqa: E402
import numpy as np  # noqa: E402

import oracle_master  # noqa: E402  (the colleague's fmpy master, used as it is)

DT = oracle_master.DT


def nearest_rank(sorted_ns: np.ndarray, q: float) -> float:
    n = len(sorted_ns)
    rank = min(max(math.ceil(q * n), 1), n)
    return float(sorted_ns[rank - 1]) * 1e-9


def count_calls(m) -> dict:
    """FMI calls that one PyMaster.step() makes, by function (counted on one extra step)."""
    counts = {"getReal": 0, "setReal": 0, "doStep": 0}
    saved = []
    for n in m.nodes:
        for name in counts:
            f = getattr(n.slave, name)
            saved.append((n.slave, name, f))

            def counted(*a, _f=f, _name=name, **k):
                counts[_name] += 1
                return _f(*a, **k)
            setattr(n.slave, name, counted)
    try:
        m.step()
    finally:
        for slave, name, f in saved:
            setattr(slave, name, f)
    return counts


def time_get_real(node, repeats: int = 20000) -> np.ndarray:
    """Per-call cost of fmpy's getReal on the controller's outputs (already evaluated: the
    importer's own cost), each call timed."""
    clock = time.perf_counter_ns
    ns = np.empty(repeats, dtype=np.int64)
    vrs = node.out_vrs
    get = node.slave.getReal
    for i in range(repeats):
        t = clock()
        get(vrs)
        ns[i] = clock() - t
    return ns


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ssp", type=Path, default=REPO / "dist" / "benchmark.ssp")
    ap.add_argument("--record", default="el-centro")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--steps", type=int, help="communication points to time (default: 10 s of record)")
    g.add_argument("--duration", type=float, help="seconds of record to time")
    args = ap.parse_args()
    steps = args.steps if args.steps is not None else round((args.duration or 10.0) / DT)
    if steps < 1:
        ap.error("at least one step")

    settings = oracle_master.RunSettings(record=args.record)
    ns = np.empty(steps, dtype=np.int64)
    clock = time.perf_counter_ns
    with oracle_master.PyMaster(args.ssp, settings) as m:
        row = m.outputs()
        for k in range(steps):
            t = clock()
            m.step()
            ns[k] = clock() - t
            row = m.outputs()
            if not all(math.isfinite(v) for v in row):
                print(f"non-finite output at step {k + 1}", file=sys.stderr)
                return 1
        calls = count_calls(m)
        call_ns = time_get_real(m.by_name["controller"])
    s = np.sort(ns)
    print(json.dumps({
        "steps": steps,
        "min_s": float(s[0]) * 1e-9,
        "mean_s": float(s.mean()) * 1e-9,
        "median_s": nearest_rank(s, 0.5),
        "p99_s": nearest_rank(s, 0.99),
        "p999_s": nearest_rank(s, 0.999),
        "max_s": float(s[-1]) * 1e-9,
        "calls_per_step": calls,
        "getreal_call_median_s": float(np.median(call_ns)) * 1e-9,
        "python": platform.python_version(),
        "fmpy": fmpy.__version__,
        "numpy": np.__version__,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
