#!/usr/bin/env python3
"""The benchmark system in libcosim (libcosimpy), from the SSP archive as shipped (for `marths bench`, peers).

`CosimExecution.from_ssp_file(SSP)` without a step size (libcosim takes the SSD's
osp:FixedStepAlgorithm@baseStepSize, 1/1024 s truncated to 976562 ns, and the SSD's parameter set), as
tests/python/tp_libcosim.py runs it. libcosim couples with its fixed-step algorithm (Jacobi: set every
connected input from the last read, fmi2DoStep every instance, read every output), with its default worker
threads. `--observer` adds a time-series observer of every Real output of every instance with room for the
whole run (what a user records; without it libcosim records nothing).

Set-up and the first WARMUP steps (`execution.step(WARMUP)`, which also initialises the instances) are not
timed; then each block is one `execution.step(BLOCK_POINTS)` call, timed with time.perf_counter_ns: a block
is libcosim's own loop, nothing of Python per point. The outputs after the last step come from the time
series (its last sample) or, without it, from a last-value observer added after the timed blocks.

Usage: .venv/bin/python scripts/bench_libcosim.py [--ssp dist/benchmark.ssp] [--blocks 10]
       [--block-points 1024] [--warmup 16] [--observer]
"""
from __future__ import annotations

import sys
import time
from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32

import marths_peers.common as bc


def main() -> int:
    args = bc.parse_args(__doc__.splitlines()[0], lambda ap: ap.add_argument(
        "--observer", action="store_true", help="record every Real output in a time-series observer"))
    from importlib.metadata import version

    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import libcosimc, wrap_function

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_ssp_file(str(args.ssp))
    slaves = {s.name.decode(): s.index for s in ex.slave_infos()}
    outputs = []  # (instance.variable, slave index, value reference)
    for inst, index in slaves.items():
        for v in ex.slave_variables(index):
            if v.causality == CosimVariableCausality.OUTPUT.value and v.type == CosimVariableType.REAL.value:
                outputs.append((f"{inst}.{v.name.decode()}", index, v.reference))
    total_steps = args.warmup + args.blocks * args.block_points
    series = None
    if args.observer:
        capacity = total_steps + 100
        series = CosimObserver.create_time_series(buffer_size=capacity)
        ex.add_observer(series)
        for _, index, vr in outputs:
            series.start_time_series(index, vr, CosimVariableType.REAL)
    if args.warmup and not ex.step(args.warmup):
        print(f"libcosim: the first {args.warmup} steps failed: {ex.status()}", file=sys.stderr)
        return 1
    clock = time.perf_counter_ns
    block_ns = []
    with bc.Timer() as timer:
        for _ in range(args.blocks):
            t0 = clock()
            ok = ex.step(args.block_points)
            block_ns.append(clock() - t0)
            if not ok:
                print(f"libcosim: a step failed: {ex.status()}", file=sys.stderr)
                return 1
    status = ex.status()
    final_points = total_steps
    final = {}
    if series is not None:
        # libcosimpy 0.0.6's wrapper drops the last sample (docs/third-party.md): the C function directly.
        fn = wrap_function(lib=libcosimc(), funcname="cosim_observer_slave_get_real_samples",
                           argtypes=[POINTER(CosimObserver), c_int, c_uint32, c_int64, c_size_t,
                                     c_double * 1, c_int64 * 1, c_int64 * 1], restype=c_int64)
        for name, index, vr in outputs:
            values, steps, times = (c_double * 1)(), (c_int64 * 1)(), (c_int64 * 1)()
            got = fn(series._CosimObserver__ptr, index, vr, total_steps, 1, values, steps, times)
            if got != 1 or steps[0] != total_steps:
                print(f"libcosim: no sample of {name} at step {total_steps} (got {got})", file=sys.stderr)
                return 1
            final[name] = values[0]
    else:
        # A last-value observer samples after each step from when it is added: one more (untimed) step.
        last = CosimObserver.create_last_value()
        ex.add_observer(last)
        if not ex.step(1):
            print(f"libcosim: the step after the timed blocks failed: {ex.status()}", file=sys.stderr)
            return 1
        status = ex.status()
        final_points += 1
        for name, index, vr in outputs:
            final[name] = last.last_real_values(index, [vr])[0]
    if int(status.current_time) != final_points * 976562:
        print(f"libcosim: at {status.current_time} ns after {final_points} steps", file=sys.stderr)
        return 1
    peer = "libcosim-observer" if args.observer else "libcosim"
    tool = f"libcosimpy {version('libcosimpy')}"
    return bc.emit(peer, tool, args, [args.block_points] * args.blocks, block_ns, None, timer, final_points, final, {},
                   {"step_ns": 976562, "instances": len(slaves), "recorded_outputs": len(outputs) if series else 0})


if __name__ == "__main__":
    sys.exit(main())
