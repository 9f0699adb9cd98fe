"""Helpers of test_third_party.py: the third-party co-simulation tools run as their users run them.

- libcosim (libcosimpy): tests/python/tp_libcosim.py in its own process;
- Ecos (ecospy): the `ecos` command-line tool shipped in the ecospy wheel, and `EcosOrderMaster`, a Python
  master (fmpy) that makes Ecos' calls in Ecos' order, to check the values Ecos records after setting a point's
  inputs (its CSV holds those; libcosim and `marths run --jacobi` record the values read before);
- the fmu-manipulation-toolbox: its `fmucontainer` command on dist/<system>-container.json, the container run by
  fmpy.

The call orders (from the tools' sources, libcosim 0.11 / Ecos 0.7.2 / toolbox 2.0; docs/third-party.md):
- libcosim fixed-step algorithm: Initialization Mode: N rounds (N instances) of "set the inputs transferred in
  the previous round, get all", then set, fmi2ExitInitializationMode, get [recorded: t0]; each step: set every
  connected input from the last get, fmi2DoStep(t_k, h) on every instance, get [recorded: t_k+1]. Time is
  integer nanoseconds: the step is 976562 ns, t_k = k * 976562e-9 s.
- Ecos fixed_step_algorithm: fmi2EnterInitializationMode, the parameter set, N rounds of "set pending, get all;
  transfer", fmi2ExitInitializationMode, get, transfer, set, get [recorded: t0]; each step: fmi2DoStep(t_k, h)
  on every instance and get; transfer; set; get [recorded: t_k+1]. h = 1/1024 s exactly, t_k = k h.
- toolbox container (parallel mode, the default): the embedded FMUs' links propagated once in the listed order
  at initialisation; each step: set all, fmi2DoStep all, get all.
"""
from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np

from marths_peers import master as om

HERE = Path(__file__).resolve().parent
DT = 1.0 / 1024.0
LIBCOSIM_STEP_NS = 976562  # libcosim: duration_cast<nanoseconds>(1/1024 s) truncates 976562.5 ns
ECOS_STEP_ARG = "0.0009765625"  # 1/1024 s, exact in decimal and in binary
TOOL_TIMEOUT_S = 900


# --------------------------------------------------------------------------- the SSD as tools see it
def ssd_xml(ssp: Path) -> str:
    with zipfile.ZipFile(ssp) as z:
        return z.read("SystemStructure.ssd").decode("utf-8")


def with_parameter(ssp: Path, out: Path, component: str, name: str, value: str) -> Path:
    """A copy of `ssp` whose SSD gives `component.name` the value text `value`, as a user editing the SSD would
    make it (the text of that one `value` attribute changes; every other entry is copied byte for byte)."""
    text = ssd_xml(ssp)
    start = text.index(f'<ssd:Component name="{component}"')
    end = text.index("</ssd:Component>", start)
    block = text[start:end]
    at = block.index(f'<ssv:Parameter name="{name}">')
    value_start = block.index('value="', at) + len('value="')
    value_end = block.index('"', value_start)
    new_text = text[:start] + block[:value_start] + value + block[value_end:] + text[end:]
    with zipfile.ZipFile(ssp) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            data = new_text.encode("utf-8") if info.filename == "SystemStructure.ssd" else zin.read(info.filename)
            zout.writestr(info, data)
    return out


# --------------------------------------------------------------------------- marths
def marths_run(marths_bin: Path, system: Path, out: Path, *args) -> dict:
    """`marths run --quiet --system SYSTEM --out OUT ARGS...`; returns the columns of results.csv and
    metrics.json."""
    cmd = [str(marths_bin), "run", "--quiet", "--system", str(system), "--out", str(out), *map(str, args)]
    env = dict(os.environ, RUST_BACKTRACE="0")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TOOL_TIMEOUT_S, env=env)
    if proc.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    with open(out / "results.csv") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = np.array([[float(x) for x in r] for r in reader])
    cols = {name: rows[:, j] for j, name in enumerate(header)}
    metrics = json.loads((out / "metrics.json").read_text())
    return {"columns": cols, "header": header, "metrics": metrics, "text": proc.stdout}


# --------------------------------------------------------------------------- libcosim
def run_libcosim(ssp: Path, out: Path, until_s: float | None = None, sets=()) -> dict:
    """tp_libcosim.py in its own process; returns {"columns", "summary", "stderr"}."""
    npz = out.with_suffix(".npz")
    cmd = [sys.executable, str(HERE / "tp_libcosim.py"), str(ssp), str(npz)]
    if until_s is not None:
        cmd += ["--until-s", repr(until_s)]
    for s in sets:
        cmd += ["--set", s]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TOOL_TIMEOUT_S)
    summary_path = out.with_suffix(".json")
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else None
    result = {"returncode": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr, "summary": summary}
    if npz.exists():
        with np.load(npz) as z:
            result["columns"] = {k: z[k] for k in z.files}
    return result


# --------------------------------------------------------------------------- Ecos
def ecos_binary() -> Path:
    import ecospy

    path = Path(ecospy.__file__).parent / "binaries" / "ecos"
    if not os.access(path, os.X_OK):
        raise AssertionError(f"{path} is not executable: scripts/setup.sh makes it so (the wheel ships it 0644)")
    return path


def run_ecos(ssp: Path, workdir: Path, stop_s: float, parameter_set: str | None = "default") -> dict:
    """`ecos simulate --path SSP --stepSize 1/1024 --stopTime T --parameterSet default --debugLogging -l debug`
    in `workdir` (it writes <ssp stem>.csv there); returns {"returncode", "stdout", "stderr", "csv", "log"}.
    Ecos 0.7.2 ignores the status of every FMI call and prints the FMUs' messages at debug level only: the
    debug log is the only place where an FMU's fmi2Error shows."""
    workdir.mkdir(parents=True, exist_ok=True)
    cmd = [str(ecos_binary()), "simulate", "--path", str(ssp), "--stepSize", ECOS_STEP_ARG,
           "--stopTime", repr(stop_s), "--debugLogging", "-l", "debug"]
    if parameter_set is not None:
        cmd += ["--parameterSet", parameter_set]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=workdir, timeout=TOOL_TIMEOUT_S)
    return {"returncode": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr,
            "csv": workdir / f"{ssp.stem}.csv", "cmd": " ".join(cmd), "log": proc.stdout + proc.stderr}


FMI_FAILURE_STATUSES = ("fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal")


def ecos_fmu_failures(log: str) -> list:
    """The FMUs' messages of a status other than fmi2OK in an Ecos debug log."""
    return [line for line in log.splitlines() if any(f"] {s} " in line for s in FMI_FAILURE_STATUSES)]


def read_ecos_csv(path: Path) -> dict:
    """Ecos' CSV as {"instance.variable": [text, ...]} plus "iterations" and "time"; the header names columns
    `instance::variable[TYPE]`, the values are printed by std::to_string (%f: 6 decimals) for reals."""
    with open(path) as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    header = [h.strip() for h in rows[0]]
    cols = {}
    for j, h in enumerate(header):
        key = h
        if "::" in h:
            inst, rest = h.split("::", 1)
            key = f"{inst}.{rest.split('[')[0]}"
        cols[key] = [r[j].strip() for r in rows[1:]]
    return cols


def ecos_text(value: float) -> str:
    """A Real as Ecos prints it: std::to_string(double), i.e. printf("%f") (correctly rounded by glibc, as
    Python's % formatting is)."""
    return "%f" % value


class EcosOrderMaster(om.PyMaster):
    """The benchmark system coupled with Ecos' call order (see the module doc), in Python (fmpy). `row` after
    `step()` is what Ecos records (outputs read after the point's inputs are set); `pre_row` the outputs read
    right after fmi2DoStep (what libcosim and `marths run --jacobi` record)."""

    def _transfer(self):
        self._pending = {n.name: [src.out[pos] for src, pos in n.in_src] for n in self.nodes}

    def _apply_sets(self, n):
        values = self._pending.pop(n.name, None)
        if values and n.in_vrs:
            n.slave.setReal(n.in_vrs, values)

    def __enter__(self):
        for n in self.nodes:
            n.slave.instantiate()
        for n, c in zip(self.nodes, self.comps):
            n.slave.setupExperiment(startTime=0.0)
            n.slave.enterInitializationMode()
            for name, _, value in c.parameters:  # Ecos applies the parameter set in Initialization Mode
                n.set_value(name, value)
        for inst, var, text in self.settings.overrides:
            n = self.by_name[inst]
            n.set_value(var, n.parse_text(var, text))
        self._pending = {}
        for _ in self.nodes:
            for n in self.nodes:
                self._apply_sets(n)
                n.read()
            self._transfer()
        for n in self.nodes:
            n.slave.exitInitializationMode()
        for n in self.nodes:
            n.read()
        self._transfer()
        for n in self.nodes:
            self._apply_sets(n)
            n.read()
        self.pre_row = self.outputs()
        return self

    def step(self):
        for n in self.nodes:
            self._apply_sets(n)  # nothing pending: Ecos set them after the previous step
            n.slave.doStep(n.steps * DT, DT)
            n.steps += 1
            n.read()
        self.pre_row = self.outputs()
        self._transfer()
        for n in self.nodes:
            self._apply_sets(n)
            n.read()
        self.macro += 1


def run_ecos_order(ssp: Path, settings: om.RunSettings, points: int):
    """(names, pre rows, post rows) of `points` points of EcosOrderMaster."""
    with EcosOrderMaster(ssp, settings) as m:
        recorded = [(m.pre_row, m.outputs()) for _ in om.each_point(m, points)]
        return m.names(), np.array([pre for pre, _ in recorded]), np.array([post for _, post in recorded])


# --------------------------------------------------------------------------- fmu-manipulation-toolbox
def build_container(dist: Path, workdir: Path, description: str = "benchmark-container.json") -> dict:
    """`fmucontainer -container DESCRIPTION -fmu-directory WORKDIR` on a copy of dist/'s FMUs and description;
    returns {"returncode", "output", "fmu"}."""
    workdir.mkdir(parents=True, exist_ok=True)
    for f in list(dist.glob("*.fmu")) + [dist / description]:
        if f.name.endswith("-container.fmu"):
            continue
        shutil.copy(f, workdir / f.name)
    exe = Path(sys.executable).parent / "fmucontainer"
    cmd = [str(exe), "-container", description, "-fmu-directory", str(workdir)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=workdir, timeout=TOOL_TIMEOUT_S)
    name = json.loads((workdir / description).read_text())["name"]
    return {"returncode": proc.returncode, "output": proc.stdout + proc.stderr, "fmu": workdir / name,
            "cmd": " ".join(cmd)}


def container_variables(fmu: Path) -> list:
    """Names of the container's Real outputs and locals (a connected output of an embedded FMU is a local
    named `<instance>.<variable>`)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return [v.name for v in md.modelVariables if v.causality in ("output", "local") and v.type == "Real"]


def run_container(fmu: Path, stop_s: float, start_values=None):
    from fmpy import simulate_fmu

    return simulate_fmu(str(fmu), stop_time=stop_s, step_size=DT, output_interval=DT,
                        output=container_variables(fmu), start_values=start_values or {})


# --------------------------------------------------------------------------- comparisons
def compare_columns(ours: dict, theirs: dict, names, rows: int, rtol: float) -> list:
    """Columns whose max |difference| over the first `rows` rows exceeds rtol times the column's max |value|
    (an identically zero column must match exactly); also any non-finite value in theirs."""
    bad = []
    for name in names:
        a = np.asarray(ours[name][:rows], dtype=float)
        b = np.asarray(theirs[name][:rows], dtype=float)
        if len(b) < rows:
            bad.append(f"{name}: {len(b)} rows, expected {rows}")
            continue
        if not np.all(np.isfinite(b)):
            k = int(np.argmax(~np.isfinite(b)))
            bad.append(f"{name}: non-finite value {b[k]} at row {k}")
            continue
        dev = np.abs(a - b)
        scale = float(np.max(np.abs(a)))
        if float(np.max(dev)) > rtol * scale:
            k = int(np.argmax(dev))
            bad.append(f"{name}: max dev {dev[k]:.3e} at row {k} (ours {a[k]!r}, theirs {b[k]!r}, scale {scale:.3e})")
    return bad


def direct_feedthrough_outputs(ssp: Path) -> set:
    """`instance.output` of every Real output that depends directly (ModelStructure) on a connected input of its
    instance: its value at a point changes when that point's inputs are set."""
    return {f"{inst}.{name}" for inst, (_, feedthrough) in om.real_outputs(ssp).items() for name in feedthrough}
