#!/usr/bin/env python3
"""The benchmark system under the generic SSP-driven Python master (for `marths bench`, peers).

The master is scripts/marths_peers/master.py's PyMaster, used as it is: it reads the SSD and couples any
system it describes through fmpy.fmi2.FMU2Slave (Gauss-Seidel in dependency order, as `marths run`; the
plant's outputs are read again after its `u` is set, 13 FMI calls per point), with the SSD's parameters
(the shipped settings: El Centro x 0.4, RCHP, nominal plant, noise on). It is generic, not tuned: per point
it walks its node list, builds each input list from (source, position) pairs and looks instances up by name.
For the loop a user writes by hand for this one system see scripts/bench_plain_fmpy.py.

Each PyMaster.step() is timed with time.perf_counter_ns, chained (one clock read per point); the outputs
after the last point are every Real output (`marths run`'s, bit for bit).

Usage: .venv/bin/python scripts/bench_fmpy_loop.py [--ssp dist/benchmark.ssp] [--blocks 10]
       [--block-points 1024] [--warmup 16]
"""
from __future__ import annotations

import platform
import sys
import time

import marths_peers.common as bc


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


def main() -> int:
    args = bc.parse_args(__doc__.splitlines()[0])
    import fmpy

    # RunSettings() are the CLI's defaults, which are the shipped SSD's values: PyMaster applies them on top of
    # the SSD; `marths bench` compares the outputs after the last point with the Rust master's on the SSD as is.
    settings = bc.master.RunSettings()
    clock = time.perf_counter_ns
    n_points = args.blocks * args.block_points
    point_ns = [0] * n_points
    block_ns = []
    with bc.master.PyMaster(args.ssp, settings) as m:
        for _ in range(args.warmup):
            m.step()
        with bc.Timer() as timer:
            j = 0
            for _ in range(args.blocks):
                t_block = t_prev = clock()
                for _ in range(args.block_points):
                    m.step()
                    now = clock()
                    point_ns[j] = now - t_prev
                    t_prev = now
                    j += 1
                block_ns.append(t_prev - t_block)
        final = dict(zip(m.names(), m.outputs()))
        calls = count_calls(m)
    tool = f"fmpy {fmpy.__version__}, Python {platform.python_version()}"
    points = args.warmup + n_points
    return bc.emit("generic-pymaster", tool, args, [args.block_points] * args.blocks, block_ns, point_ns, timer,
                   points, final, {}, {"calls_per_point": calls})


if __name__ == "__main__":
    sys.exit(main())
