#!/usr/bin/env python3
"""Instructions per communication point of the Rust master and of its peers, counted by valgrind's callgrind
(stable on a shared machine, where wall clock is not), split into the FMUs' own code and everything else.

For each peer, callgrind counts the instructions (Ir) of two runs that differ only in the number of points
(N1 and N2 = N1 + DELTA): the difference over DELTA is the cost of one point, set-up and start-up cancelled.
  - Rust master (dependency order, Jacobi): `marths run --duration T [--jacobi]`, counting only inside
    `System::step` (callgrind --toggle-collect), so that recording and the CSV do not count;
  - plain fmpy loop: scripts/bench_plain_fmpy.py --blocks B (the Python interpreter, fmpy's ctypes, the FMUs);
  - libcosim: scripts/bench_libcosim.py --blocks B (libcosim steps its instances on worker threads: the whole
    process is counted);
  - Ecos: `ecos simulate --noCsv --stopTime T` (its threads included).
The split is by object file: "FMUs" are the three FMU libraries and libm (the FMUs' sin/cos/exp/log), "rest"
is the master: its own code, libc, the C++ runtime, the interpreter. The same FMU instructions appear in every
peer (same FMUs, same inputs) up to the Jacobi coupling's and the Ecos order's own reads.

Usage: .venv/bin/python scripts/callgrind_peers.py [--marths target/release/marths] [--ssp dist/benchmark.ssp]
       [--delta 2048]
Prints one table (Markdown) on stdout. Slow: valgrind runs each program 20-100x slower (a few minutes).
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DT = 1.0 / 1024.0
FMU_OBJECTS = ("marths_structure", "marths_plant", "marths_controller", "libm.so", "libm-")


def object_totals(path: Path) -> dict:
    """Self instructions per object file of a callgrind output file."""
    names = {}
    totals = defaultdict(int)
    ob = None
    skip_next = False
    name_re = re.compile(r"^(c?ob)=\((\d+)\)(?: (.*))?$")
    with open(path) as f:
        for line in f:
            line = line.rstrip("\n")
            m = name_re.match(line)
            if m:
                kind, ident, name = m.groups()
                if name:
                    names[ident] = name
                if kind == "ob":
                    ob = names.get(ident, ident)
                continue
            if line.startswith("calls="):
                skip_next = True  # the next cost line is the call's inclusive cost
                continue
            if not line or not (line[0].isdigit() or line[0] in "+-*"):
                continue
            if skip_next:
                skip_next = False
                continue
            parts = line.split()
            if len(parts) >= 2 and ob is not None:
                totals[ob] += int(parts[1])
    return dict(totals)


def callgrind(cmd: list, out: Path, toggle: str | None = None, cwd: Path = REPO) -> dict:
    vg = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}"]
    if toggle:
        vg.append(f"--toggle-collect={toggle}")
    proc = subprocess.run(vg + [str(c) for c in cmd], capture_output=True, text=True, cwd=cwd, timeout=3600,
                          env=dict(os.environ, RUST_BACKTRACE="0"))
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} under callgrind: {proc.stderr[-1500:]}")
    return object_totals(out)


def split(totals: dict) -> tuple:
    fmu = sum(v for k, v in totals.items() if any(s in os.path.basename(k) for s in FMU_OBJECTS))
    return fmu, sum(totals.values()) - fmu


def per_point(a: dict, b: dict, delta: int) -> tuple:
    (fa, ra), (fb, rb) = split(a), split(b)
    return (fb - fa) / delta, (rb - ra) / delta


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--marths", type=Path, default=REPO / "target" / "release" / "marths")
    ap.add_argument("--ssp", type=Path, default=REPO / "dist" / "benchmark.ssp")
    ap.add_argument("--delta", type=int, default=2048, help="points between the two runs (a multiple of 1024)")
    args = ap.parse_args()
    if args.delta < 1024 or args.delta % 1024:
        ap.error("--delta must be a positive multiple of 1024")
    python = sys.executable
    ssp = args.ssp.resolve()
    blocks = (1, 1 + args.delta // 1024)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for label, extra in (("Rust master, dependency order", []), ("Rust master, Jacobi", ["--jacobi"])):
            runs = []
            for i, n in enumerate(b * 1024 for b in blocks):
                cmd = [args.marths, "run", "--quiet", "--system", ssp, "--out", tmp / f"run{i}",
                       "--duration", repr(n * DT), *extra]
                runs.append(callgrind(cmd, tmp / f"rust{i}.out", toggle="*cosim::System::step*"))
            rows.append((label, *per_point(*runs, args.delta)))
        runs = [callgrind([python, REPO / "scripts" / "bench_plain_fmpy.py", "--ssp", ssp, "--blocks", b],
                          tmp / f"plain{b}.out") for b in blocks]
        rows.append(("plain fmpy loop", *per_point(*runs, args.delta)))
        runs = [callgrind([python, REPO / "scripts" / "bench_libcosim.py", "--ssp", ssp, "--blocks", b],
                          tmp / f"libcosim{b}.out") for b in blocks]
        rows.append(("libcosim, no observer", *per_point(*runs, args.delta)))
        import ecospy

        ecos = Path(ecospy.__file__).parent / "binaries" / "ecos"
        runs = []
        for b in blocks:
            cmd = [ecos, "simulate", "--path", ssp, "--stepSize", "0.0009765625", "--stopTime",
                   repr((16 + b * 1024) * DT), "--parameterSet", "default", "--noCsv"]
            runs.append(callgrind(cmd, tmp / f"ecos{b}.out", cwd=tmp))
        rows.append(("Ecos, no CSV", *per_point(*runs, args.delta)))
    rust_rest = rows[0][2]
    print(f"Instructions per point (callgrind Ir, difference of {blocks[0] * 1024} and {blocks[1] * 1024} points)")
    print()
    print("| peer | FMUs (incl. libm) | the rest (master) | total | total / Rust master (dependency order) |")
    print("|---|---|---|---|---|")
    base = rows[0][1] + rows[0][2]
    for label, fmu, rest in rows:
        print(f"| {label} | {fmu:,.0f} | {rest:,.0f} | {fmu + rest:,.0f} | {(fmu + rest) / base:.1f}x |")
    print()
    print(f"The master's own instructions per point over the Rust master's ({rust_rest:,.0f}): "
          + ", ".join(f"{label} {rest / rust_rest:.0f}x" for label, _, rest in rows[1:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
