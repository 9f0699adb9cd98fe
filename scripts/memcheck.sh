#!/usr/bin/env bash
# Valgrind memcheck of the three FMUs and of the Rust master (docs/reliability.md, "Memory").
#
#   scripts/memcheck.sh [fmpy|master|all]      (default: all)
#
# (a) fmpy: a Python loop (fmpy.fmi2.FMU2Slave) over the four instances of the benchmark (ns, plant,
#     controller, ref) for MEMCHECK_DURATION s (default 0.2 s) of simulated time, with FMU states
#     (get, serialize, deserialize, set, free), a rejected call, fmi2Reset and fmi2FreeInstance;
# (b) master: ./target/release/marths run --duration MEMCHECK_DURATION --quiet --out <dir>.
#
# Method: valgrind --tool=memcheck --leak-check=full writes XML; the analysis below counts
#   - invalid accesses (InvalidRead/Write/Free, MismatchedFree, Overlap, uninitialised values used in
#     a jump or a syscall) that have a frame in our code: the FMUs' shared libraries
#     (marths_{controller,plant,structure}.so) or, in (b), the marths binary;
#   - definite leaks ("definitely lost") with a frame in our code, in two classes: per instance or call
#     (fail the check), and "static": the one-time data of a LazyLock/OnceLock static inside an FMU
#     library (the variable table, the benchmark constants), lost when the host dlcloses the library
#     (bounded: once per load of the library; fail the check only with MEMCHECK_STRICT=1).
# Everything else (CPython, libffi, lxml, ld.so, glibc) is reported as foreign and does not fail the
# check. Python runs with PYTHONMALLOC=malloc so that pymalloc's arenas do not hide or fake errors.
# Exit status 0 when nothing is attributable to our code, 1 otherwise, 2 on a usage or set-up error.
#
# Needs valgrind (apt-get install -y valgrind), the packaged FMUs in dist/ and target/release/marths
# (cargo build --release --workspace && ./target/release/marths package --out dist), and the venv.
set -euo pipefail
cd "$(dirname "$0")/.."

WHAT=${1:-all}
case "$WHAT" in fmpy | master | all) ;; *)
    echo "usage: $0 [fmpy|master|all]" >&2
    exit 2
    ;;
esac
OUT=${MEMCHECK_OUT:-results/memcheck}
DURATION=${MEMCHECK_DURATION:-0.2}
PY=${PYTHON:-.venv/bin/python}
DIST=${MARTHS_DIST:-dist}
MARTHS=${MARTHS_BIN:-./target/release/marths}

command -v valgrind >/dev/null || { echo "valgrind is not installed (apt-get install -y valgrind)" >&2; exit 2; }
for f in "$DIST/benchmark.ssp" "$DIST/marths_plant.fmu" "$MARTHS" "$PY"; do
    [ -e "$f" ] || { echo "$f is missing: build and package first (see the header of $0)" >&2; exit 2; }
done
mkdir -p "$OUT"
VG=(valgrind --tool=memcheck --leak-check=full --show-leak-kinds=definite --errors-for-leak-kinds=definite
    --track-origins=yes --keep-debuginfo=yes --num-callers=50 --error-limit=no --child-silent-after-fork=yes --xml=yes)

run_fmpy() {
    cat >"$OUT/fmpy_loop.py" <<'EOF'
"""The benchmark's four instances driven by fmpy for a short time, in interfaces.md's order."""
import sys
import zipfile
from pathlib import Path

from fmpy import extract
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.model_description import read_model_description

dist, duration = Path(sys.argv[1]), float(sys.argv[2])
DT = 1.0 / 1024.0
work = Path(sys.argv[3])
fmus = {}
for kind in ("structure", "plant", "controller"):
    path = dist / f"marths_{kind}.fmu"
    fmus[kind] = (read_model_description(str(path)), extract(str(path), unzipdir=str(work / kind)))


def slave(kind, name, **params):
    md, d = fmus[kind]
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.vr = {v.name: v.valueReference for v in md.modelVariables}
    s.outs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    for n, x in params.items():
        if isinstance(x, bool):
            s.setBoolean([s.vr[n]], [x])
        elif isinstance(x, int):
            s.setInteger([s.vr[n]], [x])
        elif isinstance(x, str):
            s.setString([s.vr[n]], [x])
        else:
            s.setReal([s.vr[n]], [x])
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


inst = {
    "ns": slave("structure", "ns", ground_motion="el-centro", ground_motion_scale=0.4),
    "plant": slave("plant", "plant", uncertain=True, plant_seed=3),
    "controller": slave("controller", "controller", mode=2),
    "ref": slave("structure", "ref", reference_model=True, ground_motion="el-centro"),
}


def get(name, names):
    s = inst[name]
    return dict(zip(names, s.getReal([s.vr[n] for n in names])))


def put(name, values):
    s = inst[name]
    s.setReal([s.vr[n] for n in values], list(values.values()))


n = int(round(duration / DT))
for k in range(n):
    t = k * DT
    p = get("plant", ["x_meas_1", "x_meas_2", "f_x", "m_j7", "m_j6"])
    put("ns", {"f_x": p["f_x"], "m_j7": p["m_j7"], "m_j6": p["m_j6"]})
    ns = get("ns", ["x_target_1", "x_target_2"])
    put("controller", {"x_target_1": ns["x_target_1"], "x_target_2": ns["x_target_2"],
                       "x_meas_1": p["x_meas_1"], "x_meas_2": p["x_meas_2"]})
    u = get("controller", ["u_1", "u_2"])
    put("plant", u)
    for s in inst.values():
        s.getReal([s.vr[o] for o in s.outs])
    if k == n // 2:  # FMU states: get, serialize, deserialize, set, free
        for s in inst.values():
            st = s.getFMUstate()
            blob = s.serializeFMUstate(st)
            st2 = s.deSerializeFMUstate(blob)
            s.setFMUstate(st2)
            s.freeFMUstate(st)
            s.freeFMUstate(st2)
    for s in inst.values():
        s.doStep(currentCommunicationPoint=t, communicationStepSize=DT)
# a rejected call (the error path logs), then terminate, reset, free
try:
    inst["plant"].doStep(currentCommunicationPoint=123.0, communicationStepSize=DT)
except FMICallException:
    pass
for s in inst.values():
    s.terminate()
    s.reset()
    s.freeInstance()
print(f"{n} steps of 4 instances")
EOF
    local work
    work=$(mktemp -d)
    echo "memcheck (a): fmpy loop, $DURATION s ..."
    PYTHONMALLOC=malloc "${VG[@]}" --xml-file="$OUT/fmpy.xml" "$PY" "$OUT/fmpy_loop.py" "$DIST" "$DURATION" "$work" \
        >"$OUT/fmpy.log" 2>&1 || { echo "the fmpy loop failed under valgrind: $OUT/fmpy.log" >&2; tail -20 "$OUT/fmpy.log" >&2; rm -rf "$work"; return 1; }
    rm -rf "$work"
}

run_master() {
    echo "memcheck (b): marths run --duration $DURATION ..."
    rm -rf "$OUT/master-run"
    "${VG[@]}" --xml-file="$OUT/master.xml" "$MARTHS" run --system "$DIST/benchmark.ssp" --duration "$DURATION" \
        --quiet --out "$OUT/master-run" >"$OUT/master.log" 2>&1 ||
        { echo "marths run failed under valgrind: $OUT/master.log" >&2; tail -20 "$OUT/master.log" >&2; return 1; }
}

analyse() {
    "$PY" - "$OUT" "$@" <<'EOF'
import json
import os
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

out = Path(sys.argv[1])
OURS = re.compile(r"(marths_(controller|plant|structure)\.so|/marths)$")
STATIC_INIT = re.compile(r"\b(once_lock::OnceLock<.*>::initialize|lazy_lock::LazyLock<.*>::force|once::Once::call_once)")
ACCESS = {"InvalidRead", "InvalidWrite", "InvalidFree", "MismatchedFree", "InvalidJump", "Overlap",
          "UninitCondition", "UninitValue", "SyscallParam", "ClientCheck", "FishyValue"}
report = {}
bad = 0
strict = os.environ.get("MEMCHECK_STRICT") == "1"
for case in sys.argv[2:]:
    root = ET.parse(out / f"{case}.xml").getroot()
    counts = {"invalid_access_ours": 0, "definitely_lost_ours": 0, "definitely_lost_bytes_ours": 0,
              "static_lost_on_unload": 0, "static_lost_bytes": 0,
              "invalid_access_foreign": 0, "definitely_lost_foreign": 0, "errors_total": 0}
    examples = []
    for err in root.iter("error"):
        kind = err.findtext("kind")
        frames = [(f.findtext("obj") or "", f.findtext("fn") or "", f.findtext("file") or "", f.findtext("line") or "")
                  for f in err.iter("frame")]
        ours = any(OURS.search(obj) for obj, *_ in frames)
        counts["errors_total"] += 1
        text = err.findtext("what") or err.findtext("xwhat/text") or kind
        if kind in ACCESS:
            counts["invalid_access_ours" if ours else "invalid_access_foreign"] += 1
        elif kind == "Leak_DefinitelyLost":
            # By source file where the FMU has line tables, else by function name (the shipped FMU
            # binaries have no debug information, only symbols).
            static = any(file.endswith(("lazy_lock.rs", "once_lock.rs")) or STATIC_INIT.search(fn)
                         for _, fn, file, _ in frames)
            nbytes = int(err.findtext("xwhat/leakedbytes") or 0)
            if ours and static:
                counts["static_lost_on_unload"] += 1
                counts["static_lost_bytes"] += nbytes
                kind = "Leak_DefinitelyLost (static, on unload)"
            elif ours:
                counts["definitely_lost_ours"] += 1
                counts["definitely_lost_bytes_ours"] += nbytes
            else:
                counts["definitely_lost_foreign"] += 1
        if ours and (kind in ACCESS or kind.startswith("Leak_DefinitelyLost")):
            examples.append({"kind": kind, "what": text,
                             "stack": [f"{fn} ({file}:{line})" if file else f"{fn} [{obj}]" for obj, fn, file, line in frames[:12]]})
    counts["examples"] = examples[:10]
    report[case] = counts
    bad += counts["invalid_access_ours"] + counts["definitely_lost_ours"]
    if strict:
        bad += counts["static_lost_on_unload"]
    print(f"{case:7s}: invalid accesses in our code {counts['invalid_access_ours']}, definite leaks in our code "
          f"{counts['definitely_lost_ours']} ({counts['definitely_lost_bytes_ours']} bytes), static data lost on "
          f"unload {counts['static_lost_on_unload']} blocks ({counts['static_lost_bytes']} bytes); foreign: "
          f"{counts['invalid_access_foreign']} invalid accesses, {counts['definitely_lost_foreign']} definite leaks, "
          f"{counts['errors_total']} errors in all")
    for e in [e for e in examples if "static" not in e["kind"]][:3]:
        print(f"   {e['kind']}: {e['what']}\n      " + "\n      ".join(e["stack"]))
(out / "memcheck.json").write_text(json.dumps(report, indent=1))
print("memcheck:", "CLEAN (no invalid access, no definite leak per instance or call in our code)" if bad == 0
      else f"{bad} PROBLEMS in our code",
      f"-> {out / 'memcheck.json'}")
sys.exit(1 if bad else 0)
EOF
}

cases=()
start=$SECONDS
if [ "$WHAT" = fmpy ] || [ "$WHAT" = all ]; then run_fmpy; cases+=(fmpy); fi
t_fmpy=$((SECONDS - start))
if [ "$WHAT" = master ] || [ "$WHAT" = all ]; then run_master; cases+=(master); fi
echo "valgrind time: $((SECONDS - start)) s (fmpy $t_fmpy s)"
analyse "${cases[@]}"
