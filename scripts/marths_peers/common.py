"""What the peer scripts of `marths bench` share (scripts/bench_*.py): the command line, the SSD read once at
set-up, the timed loop's bookkeeping and the one JSON object each prints on stdout.

Every peer runs the FMUs of one SSP archive (default dist/benchmark.ssp, as shipped: El Centro x 0.4, RCHP,
nominal plant, noise on) as follows:
  set-up (not timed): load, instantiate, parameterise, initialise;
  WARMUP points, not timed;
  BLOCKS x BLOCK_POINTS points, timed: each block's wall time (and, where the loop is the script's own, each
  point's, chained: one clock read per point, so the points of a block add up to the block);
  then the outputs after the last point, which `marths bench` compares with the Rust master's after as many
  points (the peer ran the same system).
The JSON object:
  {"peer", "tool", "warmup_points", "block_points": [...], "block_ns": [...], "point_ns": [...] or null,
   "final_points", "timed_wall_s", "timed_cpu_s", "final_bits": {"instance.variable": bits},
   "not_compared": {name: why}, "extra": {...}}
`block_points[i]` points took `block_ns[i]` ns; `final_bits` holds the outputs after `final_points` points from
the initial one, each as the integer of its IEEE 754 binary64 bits (exact: a JSON reader need not parse
decimal floats correctly rounded, and serde_json's default parser does not). `timed_cpu_s` is the process CPU time (all threads) over the timed points (null where the tool
runs in a process of its own): above `timed_wall_s` when the tool steps the instances on several threads.
"""
from __future__ import annotations

import argparse
import json
import struct
import sys
import time
from pathlib import Path

from . import master
from .master import read_ssd, real_outputs  # noqa: F401  (for the bench_*.py scripts)

REPO = Path(__file__).resolve().parents[2]

DT = master.DT


def parse_args(description: str, extra=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--ssp", type=Path, default=REPO / "dist" / "benchmark.ssp")
    ap.add_argument("--blocks", type=int, default=10, help="timed blocks (default 10)")
    ap.add_argument("--block-points", type=int, default=1024, help="points per timed block (default 1024)")
    ap.add_argument("--warmup", type=int, default=16, help="untimed points before the first block (default 16)")
    if extra is not None:
        extra(ap)
    args = ap.parse_args()
    if args.blocks < 1 or args.block_points < 1 or args.warmup < 0:
        ap.error("--blocks and --block-points must be >= 1, --warmup >= 0")
    return args


class Timer:
    """Process CPU and wall time over the timed points."""

    def __enter__(self):
        self.cpu0, self.wall0 = time.process_time(), time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.cpu_s = time.process_time() - self.cpu0
        self.wall_s = time.perf_counter() - self.wall0
        return False


def emit(peer: str, tool: str, args, block_points, block_ns, point_ns, timer: Timer, final_points: int,
         final: dict, not_compared: dict, extra: dict | None = None) -> int:
    if len(block_ns) != len(block_points) or (point_ns is not None and len(point_ns) != sum(block_points)):
        print(f"{peer}: {len(block_ns)} block times for {len(block_points)} blocks", file=sys.stderr)
        return 1
    bad = [k for k, v in final.items() if not (v == v and abs(v) != float("inf"))]
    if bad:
        print(f"{peer}: non-finite outputs after the last point: {bad[:5]}", file=sys.stderr)
        return 1
    print(json.dumps({
        "peer": peer,
        "tool": tool,
        "warmup_points": args.warmup,
        "block_points": [int(n) for n in block_points],
        "block_ns": [round(b) for b in block_ns],
        "point_ns": None if point_ns is None else [int(p) for p in point_ns],
        "final_points": final_points,
        "timed_wall_s": timer.wall_s,
        "timed_cpu_s": timer.cpu_s,
        "final_bits": {k: struct.unpack("<Q", struct.pack("<d", v))[0] for k, v in final.items()},
        "not_compared": not_compared,
        "extra": extra or {},
    }))
    return 0
