"""Runs an SSP archive in libcosim (libcosimpy), as a user of the archive would, and saves what it recorded.

    python tp_libcosim.py SYSTEM.ssp OUT.npz [--until-s T] [--set INSTANCE.VARIABLE=VALUE ...]

Run as its own process by test_third_party.py (a crash of the native library then fails one test with its
output instead of ending pytest). What it does, in libcosim's own terms:
- `CosimExecution.from_ssp_file(path)` without a step size: the step is the SSD's
  `osp:FixedStepAlgorithm@baseStepSize`, which libcosim truncates to integer nanoseconds;
- `--set` values become libcosim initial values (`real/integer/boolean/string_initial_value`), which libcosim
  applies before fmi2EnterInitializationMode, after the SSD's parameter set;
- a time-series observer records every Real output (causality output) of every instance at the initial point
  and after every step, with libcosim's time stamps (integer ns) and step numbers;
- `simulate_until(T)` with T (default: the SSD's DefaultExperiment stopTime) in integer nanoseconds;
- afterwards a last-value observer reads every parameter back from the instances (what the FMUs hold).

OUT.npz holds one array per `instance.variable`, plus `time_ns` and `step`; OUT.json the parameters read
back, the step size, the number of steps, libcosim's final status and the wall time of simulate_until.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import zipfile
import xml.etree.ElementTree as ET
from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32

import numpy as np
from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy._internal import libcosimc, wrap_function

SSD_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}


def default_stop_time(ssp: str) -> float:
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    de = root.find("ssd:DefaultExperiment", SSD_NS)
    if de is None or de.get("stopTime") is None:
        sys.exit(f"{ssp}: the SSD has no DefaultExperiment@stopTime; pass --until-s")
    return float(de.get("stopTime"))


def real_samples(observer, slave: int, vr: int, capacity: int):
    """Every sample held from step 0 (libcosimpy's own wrapper drops the last one: it takes the step number 0
    of the initial sample for an empty slot), as (values, step numbers, time stamps in ns)."""
    fn = wrap_function(
        lib=libcosimc(),
        funcname="cosim_observer_slave_get_real_samples",
        argtypes=[POINTER(CosimObserver), c_int, c_uint32, c_int64, c_size_t,
                  c_double * capacity, c_int64 * capacity, c_int64 * capacity],
        restype=c_int64,
    )
    values, steps, times = (c_double * capacity)(), (c_int64 * capacity)(), (c_int64 * capacity)()
    got = fn(observer._CosimObserver__ptr, slave, vr, 0, capacity, values, steps, times)
    if got < 0:
        sys.exit(f"libcosim returned no samples of slave {slave} vr {vr}")
    return np.array(values[:got]), np.array(steps[:got]), np.array(times[:got])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ssp")
    ap.add_argument("out")
    ap.add_argument("--until-s", type=float, default=None)
    ap.add_argument("--set", action="append", default=[], metavar="INSTANCE.VARIABLE=VALUE")
    args = ap.parse_args()
    log_output_level(CosimLogLevel.WARNING)
    until_s = args.until_s if args.until_s is not None else default_stop_time(args.ssp)

    ex = CosimExecution.from_ssp_file(args.ssp)
    slaves = {s.name.decode(): s.index for s in ex.slave_infos()}
    variables = {name: {v.name.decode(): v for v in ex.slave_variables(i)} for name, i in slaves.items()}

    for item in args.set:
        target, _, text = item.partition("=")
        inst, _, var = target.partition(".")
        v = variables.get(inst, {}).get(var)
        if v is None:
            sys.exit(f"--set {item}: libcosim sees no variable '{var}' on '{inst}' "
                     f"(an Enumeration is not imported by libcosim)")
        kind = CosimVariableType(v.type)
        if kind == CosimVariableType.REAL:
            ex.real_initial_value(slaves[inst], v.reference, float(text))
        elif kind == CosimVariableType.INTEGER:
            ex.integer_initial_value(slaves[inst], v.reference, int(text))
        elif kind == CosimVariableType.BOOLEAN:
            ex.boolean_initial_value(slaves[inst], v.reference, text.lower() in ("1", "true"))
        else:
            ex.string_initial_value(slaves[inst], v.reference, text)

    capacity = int(until_s * 1100) + 100  # more samples than steps of 1/1024 s
    series = CosimObserver.create_time_series(buffer_size=capacity)
    ex.add_observer(series)
    last = CosimObserver.create_last_value()
    ex.add_observer(last)
    recorded = []
    for inst, vs in variables.items():
        for name, v in vs.items():
            if v.causality == CosimVariableCausality.OUTPUT.value and v.type == CosimVariableType.REAL.value:
                series.start_time_series(slaves[inst], v.reference, CosimVariableType.REAL)
                recorded.append((f"{inst}.{name}", slaves[inst], v.reference))

    t0 = time.perf_counter()
    ok = ex.simulate_until(int(until_s * 1e9))
    wall_s = time.perf_counter() - t0
    status = ex.status()
    summary = {"ok": bool(ok), "state": str(status.state), "error_code": str(status.error_code),
               "current_time_ns": int(status.current_time), "wall_s": wall_s, "parameters": {}}

    # What the instances hold after the run.
    for inst, vs in variables.items():
        for name, v in vs.items():
            if v.causality != CosimVariableCausality.PARAMETER.value:
                continue
            i, kind = slaves[inst], CosimVariableType(v.type)
            if kind == CosimVariableType.REAL:
                value = last.last_real_values(i, [v.reference])[0]
            elif kind == CosimVariableType.INTEGER:
                value = last.last_integer_values(i, [v.reference])[0]
            elif kind == CosimVariableType.BOOLEAN:
                value = bool(last.last_boolean_values(i, [v.reference])[0])
            else:
                value = last.last_string_values(i, [v.reference])[0]
                value = value.decode() if isinstance(value, bytes) else value
            summary["parameters"][f"{inst}.{name}"] = value

    if ok:
        cols = {}
        for name, i, vr in recorded:
            values, step_numbers, times = real_samples(series, i, vr, capacity)
            cols[name] = values
            cols["step"], cols["time_ns"] = step_numbers, times
        np.savez(args.out, **cols)
        summary["samples"] = len(cols["step"])
    with open(args.out.removesuffix(".npz") + ".json", "w") as f:
        json.dump(summary, f, indent=1)
    print(json.dumps({k: summary[k] for k in summary if k != "parameters"}))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
