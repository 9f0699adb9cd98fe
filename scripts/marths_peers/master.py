"""An independent co-simulation master in Python (fmpy.fmi2.FMU2Slave) for the benchmark system.

It couples the FMUs of an SSP archive (dist/benchmark.ssp: components ns, plant, controller, ref) the way
docs/interfaces.md "One communication point" describes, with the run settings of the CLI
(`marths run --controller ... --uncertain --plant-seed N --noise-seed N --no-noise --substeps N --jacobi
--set inst.var=value`). The SSD is parsed here (xml.etree), the FMUs are extracted from the archive and
driven through their C interface only; nothing of the Rust master is called.

Gauss-Seidel (the default), at each communication point t_k = k dt, in the documented order
plant -> ns -> controller -> ref:
    plant: getReal(outputs)
    ns: setReal(f_x, m_j7, m_j6 <- plant) ; getReal(outputs)
    controller: setReal(x_target_1/2 <- ns, x_meas_1/2 <- plant) ; getReal(outputs)
    ref: getReal(outputs)
    plant: setReal(u_1, u_2 <- controller) ; getReal(outputs)   (v_1, v_2 depend on u)
    -> record every Real output
    plant: setReal(u) ; doStep(t_k, dt) on plant, ns, controller, ref (in that order)
Multi-rate (substeps N > 1): controller and plant step N times per dt with h = dt / N (the controller's
sample_time = dt / N, target_sample_time = dt), the structures once per dt (at the first sub-tick) with their
outputs held; at each later sub-tick the plant's outputs are read, the controller gets (held x_target, fresh
x_meas) and publishes, the plant gets u and is re-read, then both step.
Jacobi (libcosim's fixed-step algorithm): in Initialization Mode, as many rounds as instances of "read every
output, set every connected input"; then at each point every instance steps on inputs taken from the outputs
read at the previous point (set all inputs from the previous outputs, step all, read all).

Each instance's connected inputs are set with one fmi2SetReal of all of them (in the order of the SSD's
connections), as one importer would; the values are those of the current sources.
"""
from __future__ import annotations

import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract
from fmpy.fmi2 import FMU2Slave
from fmpy.model_description import read_model_description

DT = 1.0 / 1024.0  # the benchmark's communication step, s
ORDER = ("plant", "ns", "controller", "ref")  # interfaces.md: the dependency order of one point
CONTROLLER_MODES = {"open-loop": 0, "hinf": 1, "rchp": 2, "lqg": 3}

_NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}


@dataclass
class Component:
    name: str
    source: str
    # (name, ssv type, value) in document order; value already converted to a Python type
    parameters: list = field(default_factory=list)

    def set_param(self, name, value):
        for i, (n, _, _) in enumerate(self.parameters):
            if n == name:
                self.parameters[i] = (name, None, value)
                return
        self.parameters.append((name, None, value))


@dataclass
class Connection:
    src: str
    src_var: str
    dst: str
    dst_var: str


def parse_ssd(xml_text: str):
    """Components (document order) and connections of a SystemStructure.ssd."""
    root = ET.fromstring(xml_text)
    comps = []
    for c in root.iter(f"{{{_NS['ssd']}}}Component"):
        comp = Component(c.get("name"), c.get("source"))
        for p in c.iter(f"{{{_NS['ssv']}}}Parameter"):
            (typed,) = list(p)
            kind = typed.tag.split("}")[1]
            text = typed.get("value")
            if kind == "Real":
                value = float(text)
            elif kind in ("Integer", "Enumeration"):
                value = int(text)
            elif kind == "Boolean":
                value = {"true": True, "false": False, "1": True, "0": False}[text]
            else:
                value = text
            comp.parameters.append((p.get("name"), kind, value))
        comps.append(comp)
    conns = [
        Connection(e.get("startElement"), e.get("startConnector"), e.get("endElement"), e.get("endConnector"))
        for e in root.iter(f"{{{_NS['ssd']}}}Connection")
    ]
    return comps, conns


def read_ssd(ssp: Path):
    """Components and connections of the SystemStructure.ssd of the SSP archive `ssp` (see parse_ssd)."""
    with zipfile.ZipFile(ssp) as z:
        return parse_ssd(z.read("SystemStructure.ssd").decode("utf-8"))


def real_outputs(ssp: Path) -> dict:
    """{instance: (names of its Real outputs in model-description order, the subset of them that depends
    directly (ModelStructure) on one of the instance's connected inputs)} of the system in `ssp`."""
    comps, conns = read_ssd(ssp)
    connected = {(c.dst, c.dst_var) for c in conns}
    result = {}
    with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(ssp) as z:
        for comp in comps:
            path = Path(tmp) / Path(comp.source).name
            if not path.exists():
                path.write_bytes(z.read(comp.source))
            md = read_model_description(str(path))
            names = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
            feedthrough = {u.variable.name for u in md.outputs
                           if any((comp.name, d.name) in connected for d in u.dependencies or [])}
            result[comp.name] = (names, feedthrough & set(names))
    return result


@dataclass
class RunSettings:
    """The CLI's run settings (marths run); defaults are the CLI's defaults."""

    controller: str = "rchp"
    record: str = "el-centro"
    scale: float = 0.4
    uncertain: bool = False
    plant_seed: int = 1
    noise: bool = True
    noise_seed: int = 123
    substeps: int = 1
    jacobi: bool = False
    overrides: list = field(default_factory=list)  # [(instance, variable, text)]

    def cli_args(self) -> list:
        """The `marths run` arguments that give these settings."""
        a = ["--controller", self.controller, "--record", self.record, "--scale", repr(self.scale),
             "--plant-seed", str(self.plant_seed), "--noise-seed", str(self.noise_seed),
             "--substeps", str(self.substeps)]
        if self.uncertain:
            a.append("--uncertain")
        if not self.noise:
            a.append("--no-noise")
        if self.jacobi:
            a.append("--jacobi")
        for inst, var, text in self.overrides:
            a += ["--set", f"{inst}.{var}={text}"]
        return a


def apply_settings(comps, s: RunSettings):
    """The CLI's settings on the SSD's parameters, by component name (as documented for `marths run`)."""
    for c in comps:
        if c.name in ("ns", "ref", "target"):
            c.set_param("ground_motion", s.record)
            c.set_param("ground_motion_scale", float(s.scale))
        elif c.name == "plant":
            c.set_param("uncertain", bool(s.uncertain))
            c.set_param("plant_seed", int(s.plant_seed))
            c.set_param("noise", bool(s.noise))
            c.set_param("noise_seed", int(s.noise_seed))
        elif c.name == "controller":
            c.set_param("mode", CONTROLLER_MODES[s.controller])
            if s.substeps > 1:
                c.set_param("sample_time", DT / s.substeps)
                c.set_param("target_sample_time", DT)


class _Instance:
    def __init__(self, comp: Component, md, unzipdir: str):
        self.name = comp.name
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=comp.name)
        outs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.out_names = [v.name for v in outs]
        self.out_vrs = [v.valueReference for v in outs]
        self.out = [0.0] * len(outs)
        self.in_vrs: list = []
        self.in_src: list = []  # (source instance, position in its outputs)
        self.substeps = 1
        self.steps = 0

    def set_value(self, name, value):
        v = self.vars.get(name)
        if v is None:
            raise KeyError(f"{self.name}: no variable {name!r}")
        vr = [v.valueReference]
        if v.type == "Real":
            self.slave.setReal(vr, [float(value)])
        elif v.type in ("Integer", "Enumeration"):
            self.slave.setInteger(vr, [int(value)])
        elif v.type == "Boolean":
            self.slave.setBoolean(vr, [bool(value)])
        elif v.type == "String":
            self.slave.setString(vr, [str(value)])
        else:
            raise TypeError(v.type)

    def parse_text(self, name, text):
        t = self.vars[name].type
        if t == "Real":
            return float(text)
        if t in ("Integer", "Enumeration"):
            return int(text)
        if t == "Boolean":
            return {"true": True, "1": True, "false": False, "0": False}[text.strip()]
        return text

    def read(self):
        self.out = self.slave.getReal(self.out_vrs)

    def write_inputs(self):
        if self.in_vrs:
            self.slave.setReal(self.in_vrs, [src.out[pos] for src, pos in self.in_src])


class PyMaster:
    """The benchmark system of an SSP archive, coupled in Python. Use as a context manager."""

    def __init__(self, ssp: Path, settings: RunSettings):
        self.settings = settings
        self._tmp = tempfile.mkdtemp(prefix="oracle_master_")
        with zipfile.ZipFile(ssp) as z:
            comps, conns = parse_ssd(z.read("SystemStructure.ssd").decode("utf-8"))
            apply_settings(comps, settings)
            unzipped = {}
            for c in comps:
                if c.source not in unzipped:
                    fmu_path = Path(self._tmp) / Path(c.source).name
                    fmu_path.write_bytes(z.read(c.source))
                    unzipped[c.source] = (read_model_description(str(fmu_path)), extract(str(fmu_path)))
        self.comps = comps
        self.nodes = [_Instance(c, *unzipped[c.source]) for c in comps]  # declaration (recording) order
        self.by_name = {n.name: n for n in self.nodes}
        missing = [n for n in ORDER if n not in self.by_name]
        if missing:
            raise ValueError(f"the system lacks the components {missing}")
        for cn in conns:
            src, dst = self.by_name[cn.src], self.by_name[cn.dst]
            dst.in_vrs.append(dst.vars[cn.dst_var].valueReference)
            dst.in_src.append((src, src.out_names.index(cn.src_var)))
        if settings.substeps > 1:
            self.by_name["controller"].substeps = settings.substeps
            self.by_name["plant"].substeps = settings.substeps
        self.n_sub = max(n.substeps for n in self.nodes)
        self.macro = 0
        self._unzipdirs = [d for _, d in unzipped.values()]

    # ------------------------------------------------------------------ life cycle
    def __enter__(self):
        for n in self.nodes:
            n.slave.instantiate()
        for n, c in zip(self.nodes, self.comps):
            n.slave.setupExperiment(startTime=0.0)
            for name, _, value in c.parameters:
                n.set_value(name, value)
        for inst, var, text in self.settings.overrides:
            n = self.by_name[inst]
            n.set_value(var, n.parse_text(var, text))
        for n in self.nodes:
            n.slave.enterInitializationMode()
        if self.settings.jacobi:
            # libcosim's initial-value propagation: as many rounds as instances of "read every output,
            # then set every connected input", in Initialization Mode.
            for _ in self.nodes:
                for n in self.nodes:
                    n.read()
                for n in self.nodes:
                    n.write_inputs()
        for n in self.nodes:
            n.slave.exitInitializationMode()
        if self.settings.jacobi:
            for name in ORDER:
                self.by_name[name].read()
        else:
            self._resolve(0)
        return self

    def __exit__(self, *exc):
        for n in self.nodes:
            try:
                n.slave.terminate()
            except Exception:  # noqa: BLE001 - free whatever happens
                pass
            n.slave.freeInstance()
        shutil.rmtree(self._tmp, ignore_errors=True)
        for d in self._unzipdirs:
            shutil.rmtree(d, ignore_errors=True)
        return False

    # ------------------------------------------------------------------ stepping
    def _due(self, n: _Instance, tick: int) -> bool:
        return tick % (self.n_sub // n.substeps) == 0

    def _resolve(self, tick: int):
        """One communication (sub-)point in the order plant -> ns -> controller -> ref."""
        p, ns, c, ref = (self.by_name[k] for k in ORDER)
        p.read()  # plant outputs: no feedthrough of u into them except v_1/v_2
        if self._due(ns, tick):
            ns.write_inputs()  # f_x, m_j7, m_j6 from the plant
            ns.read()
        c.write_inputs()  # x_target (ns, held between structure steps), x_meas (plant)
        c.read()
        if self._due(ref, tick):
            ref.read()
        p.write_inputs()  # u from the controller
        p.read()  # v_1, v_2 depend on u

    def time(self) -> float:
        return self.macro * DT

    def outputs(self) -> list:
        row = []
        for n in self.nodes:
            row.extend(n.out)
        return row

    def names(self) -> list:
        return [f"{n.name}.{v}" for n in self.nodes for v in n.out_names]

    def step(self):
        if self.settings.jacobi:
            order = [self.by_name[k] for k in ORDER]
            for n in order:  # all inputs from the previous point's outputs
                n.write_inputs()
            for n in order:
                n.slave.doStep(n.steps * DT, DT)
                n.steps += 1
            for n in order:
                n.read()
            self.macro += 1
            return
        for tick in range(self.n_sub):
            if tick > 0:
                self._resolve(tick)
            order = [self.by_name[k] for k in ORDER]
            self.by_name["plant"].write_inputs()  # the command, set before stepping
            for n in order:
                if self._due(n, tick):
                    h = DT / n.substeps
                    n.slave.doStep(n.steps * h, h)
                    n.steps += 1
        self.macro += 1
        self._resolve(0)


def each_point(master: PyMaster, points: int):
    """`master` at each of `points` communication points: the initial one, then after each step."""
    for k in range(points):
        if k > 0:
            master.step()
        yield master


def run(ssp: Path, settings: RunSettings, points: int):
    """(names, times, rows) of `points` communication points, recorded as `marths run` records them."""
    with PyMaster(ssp, settings) as m:
        recorded = [(m.time(), m.outputs()) for _ in each_point(m, points)]
        return m.names(), [t for t, _ in recorded], [row for _, row in recorded]
