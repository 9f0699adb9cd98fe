#!/usr/bin/env python3
"""The benchmark system in a plain fmpy loop, the one a user writes by hand (for `marths bench`, peers).

Set-up (not timed): the FMUs of the SSP archive are extracted, instantiated with fmpy.fmi2.FMU2Slave, given
the SSD's parameters and initialised; the value references of each instance's Real outputs and connected
inputs are looked up once, and each input's source (instance, position in its outputs) is resolved from the
SSD's connections. In Initialization Mode nothing is propagated: the first point reads and sets as every
later one does (as `marths run` resolves its initial point).

One communication point t_k, in the dependency order of docs/interfaces.md, 11 FMI calls:
    p  = plant.getReal(plant outputs)
    ns.setReal(f_x, m_j7, m_j6 <- p);                   n = ns.getReal(ns outputs)
    controller.setReal(x_target <- n, x_meas <- p);     c = controller.getReal(controller outputs)
    r  = ref.getReal(ref outputs)
    plant.setReal(u <- c)
    doStep(t_k, 1/1024 s) on plant, ns, controller, ref
The plant's outputs are read once per point, before its `u` is set: those that depend directly on `u`
(`v_1`, `v_2`, not connected) are a point behind `marths run`'s and are left out of the comparison; every
other output equals `marths run`'s bit for bit. Each point is timed around the whole point (the 11 calls and
the Python between them) with time.perf_counter_ns, chained: one clock read per point.

After the timed points it counts the calls of one more point and times 20 000 fmpy getReal calls of the
controller's outputs (fmpy's own cost per call).

Usage: .venv/bin/python scripts/bench_plain_fmpy.py [--ssp dist/benchmark.ssp] [--blocks 10]
       [--block-points 1024] [--warmup 16]
"""
from __future__ import annotations

import platform
import shutil
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import marths_peers.common as bc


def main() -> int:
    args = bc.parse_args(__doc__.splitlines()[0])
    import fmpy
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    comps, conns = bc.read_ssd(args.ssp)
    tmp = Path(tempfile.mkdtemp(prefix="bench_plain_fmpy_"))
    slaves, outs, ins, unzipped = {}, {}, {}, []
    try:
        with zipfile.ZipFile(args.ssp) as z:
            for c in comps:
                fmu = tmp / f"{c.name}.fmu"
                fmu.write_bytes(z.read(c.source))
                md = read_model_description(str(fmu))
                unzipdir = extract(str(fmu))
                unzipped.append(unzipdir)
                s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=c.name)
                s.instantiate()
                s.setupExperiment(startTime=0.0)
                variables = {v.name: v for v in md.modelVariables}
                for name, _, value in c.parameters:
                    v = variables[name]
                    setter = {"Real": s.setReal, "Integer": s.setInteger, "Enumeration": s.setInteger,
                              "Boolean": s.setBoolean, "String": s.setString}[v.type]
                    setter([v.valueReference], [value])
                real_outs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
                outs[c.name] = ([v.name for v in real_outs], [v.valueReference for v in real_outs])
                ins[c.name] = ([], [])  # (input value references, (source, position) per input)
                slaves[c.name] = (s, variables)
        for cn in conns:
            vrs, sources = ins[cn.dst]
            vrs.append(slaves[cn.dst][1][cn.dst_var].valueReference)
            sources.append((cn.src, outs[cn.src][0].index(cn.src_var)))
        for s, _ in slaves.values():
            s.enterInitializationMode()
            s.exitInitializationMode()
        return run(args, fmpy, slaves, outs, ins)
    finally:
        for s, _ in slaves.values():
            try:
                s.terminate()
            except Exception:  # noqa: BLE001 - free whatever happens
                pass
            s.freeInstance()
        shutil.rmtree(tmp, ignore_errors=True)
        for d in unzipped:
            shutil.rmtree(d, ignore_errors=True)


def run(args, fmpy, slaves, outs, ins) -> int:
    plant, ns, ctrl, ref = (slaves[k][0] for k in ("plant", "ns", "controller", "ref"))
    p_vrs, n_vrs, c_vrs, r_vrs = (outs[k][1] for k in ("plant", "ns", "controller", "ref"))
    if ins["ref"][0]:
        print("plain loop: ref has connected inputs; this loop is written for the shipped system", file=sys.stderr)
        return 1
    # Inputs as the hand-written loop indexes them: ns and plant from one source each, the controller from
    # ns (targets) and the plant (measurements), in one setReal.
    def positions(dst, src):
        return [pos for s, pos in ins[dst][1] if s == src]

    ns_in_vrs, ns_from_p = ins["ns"][0], positions("ns", "plant")
    p_in_vrs, p_from_c = ins["plant"][0], positions("plant", "controller")
    c_pairs = list(zip(ins["controller"][0], ins["controller"][1]))
    c_in_vrs = [vr for vr, (s, _) in c_pairs if s == "ns"] + [vr for vr, (s, _) in c_pairs if s == "plant"]
    c_from_n, c_from_p = positions("controller", "ns"), positions("controller", "plant")
    if len(ns_from_p) != len(ns_in_vrs) or len(p_from_c) != len(p_in_vrs) or \
            len(c_from_n) + len(c_from_p) != len(c_in_vrs):
        print("plain loop: the system's connections are not the shipped benchmark's", file=sys.stderr)
        return 1

    dt = bc.DT
    clock = time.perf_counter_ns

    def run_points(k0: int, count: int, point_ns: list, j: int) -> int:
        """The points k0 .. k0 + count - 1, written out as a user writes the loop; point i's time goes to
        point_ns[j + i] (chained: one clock read per point). Returns the time of them all, ns."""
        t_block = t_prev = clock()
        for k in range(k0, k0 + count):
            p = plant.getReal(p_vrs)
            ns.setReal(ns_in_vrs, [p[i] for i in ns_from_p])
            n = ns.getReal(n_vrs)
            ctrl.setReal(c_in_vrs, [n[i] for i in c_from_n] + [p[i] for i in c_from_p])
            c = ctrl.getReal(c_vrs)
            ref.getReal(r_vrs)
            plant.setReal(p_in_vrs, [c[i] for i in p_from_c])
            t = k * dt
            plant.doStep(t, dt)
            ns.doStep(t, dt)
            ctrl.doStep(t, dt)
            ref.doStep(t, dt)
            now = clock()
            point_ns[j] = now - t_prev
            t_prev = now
            j += 1
        return t_prev - t_block

    run_points(0, args.warmup, [0] * args.warmup, 0)
    k = args.warmup
    point_ns = [0] * (args.blocks * args.block_points)
    block_ns = []
    with bc.Timer() as timer:
        for b in range(args.blocks):
            block_ns.append(run_points(k, args.block_points, point_ns, b * args.block_points))
            k += args.block_points

    # The outputs at the point reached (read as the next point would read them).
    final, not_compared = {}, {}
    stale = bc.real_outputs(args.ssp)["plant"][1]
    p, n, c, r = plant.getReal(p_vrs), None, None, None
    ns.setReal(ns_in_vrs, [p[i] for i in ns_from_p])
    n = ns.getReal(n_vrs)
    ctrl.setReal(c_in_vrs, [n[i] for i in c_from_n] + [p[i] for i in c_from_p])
    c = ctrl.getReal(c_vrs)
    r = ref.getReal(r_vrs)
    for inst, values in (("plant", p), ("ns", n), ("controller", c), ("ref", r)):
        for name, v in zip(outs[inst][0], values):
            key = f"{inst}.{name}"
            if inst == "plant" and name in stale:
                not_compared[key] = "read before the point's u is set (depends directly on u)"
            else:
                final[key] = v

    calls = count_calls(slaves, lambda: run_points(k, 1, [0], 0))
    get_ns = []
    get = ctrl.getReal
    for _ in range(20000):
        t0 = clock()
        get(c_vrs)
        get_ns.append(clock() - t0)
    get_ns.sort()
    tool = f"fmpy {fmpy.__version__}, Python {platform.python_version()}"
    extra = {"calls_per_point": calls, "getreal_call_median_s": get_ns[len(get_ns) // 2] * 1e-9}
    return bc.emit("plain-fmpy", tool, args, [args.block_points] * args.blocks, block_ns, point_ns, timer, k,
                   final, not_compared, extra)


def count_calls(slaves, one_point) -> dict:
    """FMI calls of one point, by function (counted on one extra point by wrapping the slaves' methods)."""
    counts = {"getReal": 0, "setReal": 0, "doStep": 0}
    saved = []
    for s, _ in slaves.values():
        for name in counts:
            f = getattr(s, name)
            saved.append((s, name, f))

            def counted(*a, _f=f, _name=name, **kw):
                counts[_name] += 1
                return _f(*a, **kw)
            setattr(s, name, counted)
    try:
        one_point()
    finally:
        for s, name, f in saved:
            setattr(s, name, f)
    return counts


if __name__ == "__main__":
    sys.exit(main())
