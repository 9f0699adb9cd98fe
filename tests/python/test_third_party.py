"""The shipped system in the co-simulation tools people already use (docs/third-party.md).

1. dist/benchmark.ssp and dist/tracking.ssp: valid against the SSP 1.0 schema, read by pyssp-standard, with
   what libcosim and Ecos need (one parameter-set name, DefaultExperiment start and stop, the OSP step).
2. libcosim (libcosimpy) runs dist/benchmark.ssp as shipped over the whole El Centro record with RCHP: finite,
   equal to `marths run --jacobi` to 1e-9 of each column's scale, the SSD's parameters applied; the controller
   mode and the plant's estimator are selected through libcosim initial values.
3. Ecos (ecospy's `ecos simulate`) runs it as shipped with `--parameterSet default`: every column equal, to the
   precision its CSV prints, to `marths run --jacobi` (the outputs that do not depend on a point's inputs) or
   to a Python master in Ecos' call order (those Ecos reads after setting the point's inputs).
4. A container of the system built by the fmu-manipulation-toolbox from dist/benchmark-container.json, run by
   fmpy: equal to `marths run --jacobi` to 1e-9.
5. `marths run --jacobi` with RCHP on the three records: stable, J8/J10 within 0.1 point of the ordered run,
   J1 within one sample of the ordered run's.
6. Every FMU accepts libcosim's integer-nanosecond steps (976562e-9 s at t = k 976562e-9 s) with the outputs of
   1/1024 s steps; an integer multiple of the sample time runs that many samples.
7. No importer receives fmi2OK with a non-finite output: opposite commands of 200 mm drive the plant's coupler
   out of its kinematic range; the call that would produce NaN returns fmi2Error and the log names the variable.

Alignment: every tool records the initial point and one row per step, so rows are compared by index (libcosim's
time stamps are k * 976562 ns, Ecos prints its time with 6 significant digits).
"""
from __future__ import annotations

import math
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from marths_peers import master as om
import third_party as tp

DT = 1.0 / 1024.0
ONE_SAMPLE_MS = 1000.0 / 1024.0
EL_CENTRO_END_S = 41.18  # data/ground_motions/ElCentroAccelNoScaling.csv: last time stamp
EL_CENTRO_POINTS = round(EL_CENTRO_END_S / DT) + 1  # 42169: marths run's points (0 ..= round(T/dt))
# Same FMUs, same calls: bit-identical is expected. libcosim's clock is integer ns (t_k = k 976562 ns instead
# of k/1024 s); the FMUs treat each step as one sample, so the values must not move by more than:
LIBCOSIM_RTOL = 1e-9
CONTAINER_RTOL = 1e-9
METRIC_POINT_TOL = 0.1  # J8/J10 under Jacobi vs ordered run, percentage points
SELECTION_DURATION_S = 10.0  # controller / estimator selection runs (the record's first 10 s)
REPO = Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def ssp(dist) -> Path:
    return Path(dist) / "benchmark.ssp"


@pytest.fixture(scope="session")
def jacobi_el_centro(marths_bin, ssp, tmp_path_factory) -> dict:
    """`marths run --jacobi` (RCHP, El Centro, the shipped settings) over the whole record, with the
    realizability of the dependency-ordered run beside it."""
    run = tp.marths_run(marths_bin, ssp, tmp_path_factory.mktemp("jacobi_el_centro"), "--jacobi")
    ordered = tp.marths_run(marths_bin, ssp, tmp_path_factory.mktemp("ordered_el_centro"))
    run["ordered_realizability"] = ordered["metrics"]["realizability"]
    return run


@pytest.fixture(scope="session")
def libcosim_el_centro(ssp, tmp_path_factory) -> dict:
    """libcosim on dist/benchmark.ssp as shipped, to the SSD's stop time."""
    return tp.run_libcosim(ssp, tmp_path_factory.mktemp("libcosim") / "el_centro")


def _require_run(result: dict, what: str):
    if result["returncode"] != 0 or "columns" not in result:
        pytest.fail(f"{what} failed (exit {result['returncode']}):\n{result.get('stdout', '')}\n"
                    f"{result.get('stderr', '')[-4000:]}", pytrace=False)


# --------------------------------------------------------------------------- 1. the SSP files
@pytest.mark.parametrize("name,record", [("benchmark.ssp", "ElCentroAccelNoScaling.csv"),
                                         ("tracking.ssp", "KobeAccelNoScaling.csv")])
def test_shipped_ssp_is_valid_and_carries_what_tools_read(dist, name, record):
    import xmlschema
    import xml.etree.ElementTree as ET
    from pyssp_standard.ssp import SSP
    import pyssp_standard

    path = Path(dist) / name
    xml = tp.ssd_xml(path)
    xsd = Path(pyssp_standard.__file__).parent / "resources" / "SystemStructureDescription.xsd"
    schema = xmlschema.XMLSchema10(str(xsd))
    errors = [str(e) for e in schema.iter_errors(xml)]
    assert not errors, f"{name}: not valid against the SSP 1.0 schema:\n" + "\n".join(errors[:5])

    end_s = float((REPO / "data" / "ground_motions" / record).read_text().strip().splitlines()[-1].split(",")[0])
    with SSP(str(path), mode="r") as archive, archive.system_structure as ssd:
        assert ssd.default_experiment is not None, f"{name}: no DefaultExperiment"
        assert (ssd.default_experiment.start_time, ssd.default_experiment.stop_time) == (0.0, end_s)
        names = [e.name for e in ssd.system.elements]
    assert names[:3] == (["ns", "plant", "controller"] if name == "benchmark.ssp" else ["target", "plant", "controller"])

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
          "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
    root = ET.fromstring(xml)
    sets = list(root.iter(f"{{{ns['ssv']}}}ParameterSet"))
    assert sets and {s.get("name") for s in sets} == {"default"}, "Ecos selects parameter sets by one name"
    algo = root.findall("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']"
                        "/osp:Algorithm/osp:FixedStepAlgorithm", ns)
    assert len(algo) == 1 and float(algo[0].get("baseStepSize")) == DT, "libcosim's step annotation"
    # libcosim and Ecos match these prefixes literally.
    for prefix in ("<ssd:SystemStructureDescription", "<ssv:ParameterSet", "<ssc:Annotation", "<osp:FixedStepAlgorithm"):
        assert prefix in xml
    for c in root.iter(f"{{{ns['ssd']}}}Connection"):
        assert c.get("startElement") and c.get("endElement"), \
            f"{name}: a connection to a system connector (libcosim and Ecos reject it): {c.attrib}"


# --------------------------------------------------------------------------- 2. libcosim
def test_libcosim_runs_shipped_ssp_like_marths_jacobi(libcosim_el_centro, jacobi_el_centro):
    lc = libcosim_el_centro
    _require_run(lc, "libcosim on dist/benchmark.ssp")
    cols, summary = lc["columns"], lc["summary"]
    # The step is the SSD's 1/1024 s truncated to integer ns; libcosim steps until less than 1 % of a step
    # is left before the stop time, which its nanosecond drift (0.5 ns per step) makes one step more.
    stop_ns = int(EL_CENTRO_END_S * 1e9)
    steps = next(k for k in range(10**6) if stop_ns - k * tp.LIBCOSIM_STEP_NS < 0.01 * tp.LIBCOSIM_STEP_NS)
    assert summary["samples"] == steps + 1 == EL_CENTRO_POINTS + 1, summary
    np.testing.assert_array_equal(cols["time_ns"], np.arange(steps + 1, dtype=np.int64) * tp.LIBCOSIM_STEP_NS)
    np.testing.assert_array_equal(cols["step"], np.arange(steps + 1))
    ours = jacobi_el_centro["columns"]
    names = [n for n in jacobi_el_centro["header"] if n != "time"]
    assert sorted(names) == sorted(k for k in cols if "." in k), "libcosim records other outputs than marths"
    bad = tp.compare_columns(ours, cols, names, EL_CENTRO_POINTS, LIBCOSIM_RTOL)
    # The extra row (t = 41.1806 s, past the record) must be finite too.
    bad += [f"{n}: non-finite in the last row" for n in names if not math.isfinite(cols[n][-1])]
    assert not bad, f"libcosim vs marths run --jacobi ({len(bad)} of {len(names)} columns):\n" + "\n".join(bad)


def test_rchp_command_is_realizable_in_libcosim(libcosim_el_centro, jacobi_el_centro):
    """RCHP's command as libcosim runs the shipped SSP (one step of delay on every connection): the valve
    voltages stay within +-3.8 V and the command's content above 100 Hz within 2x of the dependency-ordered
    run's (numpy spectra of the recorded v_1, v_2; marths' own figure for the ordered run)."""
    lc = libcosim_el_centro
    _require_run(lc, "libcosim on dist/benchmark.ssp")
    ordered = jacobi_el_centro["ordered_realizability"]
    for i in (1, 2):
        v = np.asarray(lc["columns"][f"plant.v_{i}"][:EL_CENTRO_POINTS])
        assert np.max(np.abs(v)) <= 3.8, f"v_{i} peaks at {np.max(np.abs(v)):.3f} V in libcosim"
        spectrum = np.fft.rfft(v - v.mean())
        f = np.fft.rfftfreq(len(v), 1 / 1024)
        hf_v = math.sqrt(2 * np.sum(np.abs(spectrum[f > 100]) ** 2) / len(v) ** 2)
        mm_per_v = (7.4921 * 1.053, 7.3907 * 1.055)[i - 1]
        assert hf_v * mm_per_v <= 2 * ordered[f"hf_rms_mm_{i}"], (i, hf_v * mm_per_v, ordered)


def test_libcosim_applies_the_ssd_parameters(libcosim_el_centro):
    lc = libcosim_el_centro
    _require_run(lc, "libcosim on dist/benchmark.ssp")
    p = lc["summary"]["parameters"]
    assert (p.get("ref.reference_model"), p.get("ns.reference_model")) == (True, False), p
    for inst in ("ns", "ref"):
        assert (p.get(f"{inst}.ground_motion"), p.get(f"{inst}.ground_motion_scale")) == ("el-centro", 0.4), p
    assert p.get("controller.mode") == 2, f"controller.mode not applied (an Enumeration libcosim skips?): {p}"
    # ns gets the ground motion: 0.4 x the record, linearly interpolated at t_k = k/1024 s (each step one sample).
    rec = np.loadtxt(REPO / "data" / "ground_motions" / "ElCentroAccelNoScaling.csv", delimiter=",", skiprows=1)
    t = np.arange(EL_CENTRO_POINTS) * DT
    expected = 0.4 * np.interp(t, rec[:, 0], rec[:, 1])
    for inst in ("ns", "ref"):
        np.testing.assert_allclose(lc["columns"][f"{inst}.ag_applied"][:EL_CENTRO_POINTS], expected,
                                   rtol=0, atol=1e-12, err_msg=f"{inst}.ag_applied is not 0.4 x El Centro")
    # ref is the whole reference frame: it ignores the (unconnected) interface forces and differs from ns.
    assert np.max(np.abs(lc["columns"]["ref.x"] - lc["columns"]["ns.x"])) > 0.01 * np.max(np.abs(lc["columns"]["ref.x"]))


@pytest.mark.parametrize("controller,sets", [("hinf", ["controller.mode=1"]),
                                             ("lqg", ["controller.mode=3", "plant.estimator=1"])])
def test_libcosim_selects_controller_and_estimator(ssp, marths_bin, tmp_path, controller, sets):
    lc = tp.run_libcosim(ssp, tmp_path / "lc", until_s=SELECTION_DURATION_S, sets=sets)
    _require_run(lc, f"libcosim with {sets}")
    for s in sets:
        inst_var, value = s.split("=")
        assert lc["summary"]["parameters"][inst_var] == int(value), lc["summary"]["parameters"]
    args = ["--jacobi", "--controller", controller, "--duration", SELECTION_DURATION_S]
    if "plant.estimator=1" in sets:
        args += ["--set", "plant.estimator=1"]
    ours = tp.marths_run(marths_bin, ssp, tmp_path / "marths", *args)
    names = [n for n in ours["header"] if n != "time"]
    n = len(ours["columns"]["time"])
    bad = tp.compare_columns(ours["columns"], lc["columns"], names, n, LIBCOSIM_RTOL)
    assert not bad, f"libcosim {sets} vs marths run {' '.join(map(str, args))}:\n" + "\n".join(bad)


# --------------------------------------------------------------------------- 3. Ecos
def _ecos_vs_ours(ecos_csv: Path, ssp: Path, ours: dict, settings: om.RunSettings):
    ecos = tp.read_ecos_csv(ecos_csv)
    names = [n for n in ours["header"] if n != "time"]
    points = len(ours["columns"]["time"])
    assert len(ecos["iterations"]) == points, f"Ecos wrote {len(ecos['iterations'])} rows, marths {points}"
    assert ecos["iterations"] == [str(k) for k in range(points)]
    feedthrough = tp.direct_feedthrough_outputs(ssp)
    assert {"controller.u_1", "ns.x_target_1", "plant.v_1"} <= feedthrough, feedthrough
    # The Python master in Ecos' order: its values read right after fmi2DoStep must be marths' (the same
    # algorithm), its values read after setting the inputs what Ecos prints.
    py_names, pre, post = tp.run_ecos_order(ssp, settings, points)
    assert py_names == names
    pre_bad = tp.compare_columns(ours["columns"], {n: pre[:, j] for j, n in enumerate(names)}, names, points, 0.0)
    assert not pre_bad, "Ecos-order Python master (before the inputs are set) vs marths run --jacobi:\n" + "\n".join(pre_bad)
    bad = []
    for j, name in enumerate(names):
        expected = post[:, j] if name in feedthrough else ours["columns"][name]
        assert name in feedthrough or np.array_equal(post[:, j], ours["columns"][name]), name
        printed = ecos[name]
        for k in range(points):
            if printed[k] != tp.ecos_text(expected[k]):
                bad.append(f"{name}: row {k}: Ecos {printed[k]}, expected {tp.ecos_text(expected[k])}"
                           f" ({'after' if name in feedthrough else 'before'} the inputs are set)")
                break
    assert not bad, f"Ecos CSV ({len(bad)} of {len(names)} columns differ in print):\n" + "\n".join(bad)
    return ecos


def test_ecos_runs_shipped_ssp_like_marths_jacobi(ssp, jacobi_el_centro, tmp_path):
    from pyssp_standard.ssp import SSP

    with SSP(str(ssp), mode="r") as archive, archive.system_structure as ssd:
        stop_s = ssd.default_experiment.stop_time  # the Ecos CLI does not read it: its user passes it
    run = tp.run_ecos(ssp, tmp_path, stop_s)
    assert run["returncode"] == 0 and run["csv"].exists(), f"{run['cmd']}:\n{run['log'][-3000:]}"
    failures = tp.ecos_fmu_failures(run["log"])
    assert not failures, "Ecos carries on after an FMU fails; its log has:\n" + "\n".join(failures[:10])
    assert "Parameterset 'default' applied to 3 instances" in run["log"], run["log"][-3000:]
    ecos = _ecos_vs_ours(run["csv"], ssp, jacobi_el_centro, om.RunSettings(jacobi=True))
    # The parameter set was applied (Ecos logs the parameters too).
    assert set(ecos["ref.reference_model"]) == {"1"} and set(ecos["ns.reference_model"]) == {"0"}
    assert set(ecos["controller.mode"]) == {"2"}
    assert set(ecos["ns.ground_motion_scale"]) == {"0.400000"}
    assert max(abs(float(x)) for x in ecos["ns.ag_applied"]) > 1.0, "ns got no ground motion"


def test_ecos_without_the_parameter_set_applies_nothing(ssp, tmp_path):
    """Why `--parameterSet default` is part of the command: without it Ecos applies no SSD parameter."""
    run = tp.run_ecos(ssp, tmp_path, 0.05, parameter_set=None)
    assert run["returncode"] == 0, run["log"][-3000:]
    assert "Parameterset" not in run["log"]
    ecos = tp.read_ecos_csv(run["csv"])
    assert set(ecos["ref.reference_model"]) == {"0"}, "the FMU default (false) was expected without the set"


@pytest.mark.parametrize("controller,component,parameter,value", [("hinf", "controller", "mode", "1"),
                                                                  ("lqg", "controller", "mode", "3")])
def test_ecos_selects_controller(ssp, marths_bin, tmp_path, controller, component, parameter, value):
    variant = tp.with_parameter(ssp, tmp_path / f"benchmark-{controller}.ssp", component, parameter, value)
    run = tp.run_ecos(variant, tmp_path / "ecos", SELECTION_DURATION_S)
    assert run["returncode"] == 0 and run["csv"].exists(), run["log"][-3000:]
    assert not tp.ecos_fmu_failures(run["log"]), tp.ecos_fmu_failures(run["log"])[:10]
    ours = tp.marths_run(marths_bin, ssp, tmp_path / "marths", "--jacobi", "--controller", controller,
                         "--duration", SELECTION_DURATION_S)
    ecos = _ecos_vs_ours(run["csv"], variant, ours, om.RunSettings(jacobi=True, controller=controller))
    assert set(ecos[f"{component}.{parameter}"]) == {value}


# --------------------------------------------------------------------------- 4. toolbox container
@pytest.fixture(scope="session")
def container(dist, tmp_path_factory) -> dict:
    built = tp.build_container(Path(dist), tmp_path_factory.mktemp("container"))
    if built["returncode"] != 0 or not built["fmu"].exists():
        pytest.fail(f"{built['cmd']} failed:\n{built['output'][-4000:]}", pytrace=False)
    return built


def test_container_uses_parallel_coupling_in_dependency_order(container):
    with zipfile.ZipFile(container["fmu"]) as z:
        txt = z.read("resources/container.txt").decode().splitlines()
    flags = txt[txt.index("# Container flags <MT> <Profiling> <Sequential>") + 1]
    assert flags.split() == ["0", "0", "0"], f"not the parallel mono-thread mode: {flags}"
    step = float(txt[txt.index("# Internal time step in seconds") + 1])
    assert step == DT
    fmus = [line.split()[0] for line in txt if line.endswith(".fmu 2 0")]
    assert fmus == ["plant.fmu", "ns.fmu", "controller.fmu", "ref.fmu"], fmus
    # The links are propagated at initialisation in this order: the loop through the plant is cut before the
    # plant (its command only reaches v_1, v_2), then the forces reach ns and ns, plant reach the controller.
    order = [int(i) for i in txt[txt.index("# Initialization order of the embedded FMU's") + 1].split()]
    assert [i for i in order if i != 3] == [0, 1, 2], order


def test_container_under_fmpy_matches_marths_jacobi(container, jacobi_el_centro):
    result = tp.run_container(container["fmu"], EL_CENTRO_END_S)
    names = [n for n in jacobi_el_centro["header"] if n != "time"]
    missing = [n for n in names if n not in result.dtype.names]
    assert not missing, f"the container does not expose {missing}"
    # fmpy ends with a partial step from 42168/1024 s to 41.18 s; the container runs no FMU step shorter than
    # its 1/1024 s and holds its values: one more row, equal to the last point's.
    assert len(result) == EL_CENTRO_POINTS + 1 and result["time"][-1] == EL_CENTRO_END_S, result["time"][-3:]
    assert all(result[n][-1] == result[n][-2] for n in names)
    theirs = {n: result[n] for n in names}
    bad = tp.compare_columns(jacobi_el_centro["columns"], theirs, names, EL_CENTRO_POINTS, CONTAINER_RTOL)
    assert not bad, "container (fmpy) vs marths run --jacobi:\n" + "\n".join(bad)


def test_container_selects_controller_through_its_parameters(container, marths_bin, ssp, tmp_path):
    result = tp.run_container(container["fmu"], SELECTION_DURATION_S, {"controller.mode": 1})
    ours = tp.marths_run(marths_bin, ssp, tmp_path, "--jacobi", "--controller", "hinf", "--duration", SELECTION_DURATION_S)
    names = [n for n in ours["header"] if n != "time"]
    bad = tp.compare_columns(ours["columns"], {n: result[n] for n in names}, names, len(ours["columns"]["time"]),
                             CONTAINER_RTOL)
    assert not bad, "container with controller.mode = 1 vs marths run --jacobi --controller hinf:\n" + "\n".join(bad)


# --------------------------------------------------------------------------- 5. RCHP under Jacobi
@pytest.mark.parametrize("record", ["el-centro", "kobe", "morgan-hill"])
def test_rchp_under_jacobi_is_stable_and_close_to_the_ordered_run(marths_bin, ssp, tmp_path, record):
    ordered_run = tp.marths_run(marths_bin, ssp, tmp_path / "ordered", "--record", record)["metrics"]
    jacobi_run = tp.marths_run(marths_bin, ssp, tmp_path / "jacobi", "--record", record, "--jacobi")["metrics"]
    ordered, jacobi = ordered_run["metrics"], jacobi_run["metrics"]
    bad = []
    r = jacobi_run["realizability"]
    if not r["realizable"]:
        bad.append(f"Jacobi command not realizable: peak {r['peak_v_1']:.3f} / {r['peak_v_2']:.3f} V")
    for key in ordered:
        if key.startswith(("J8_", "J10_")) and not abs(jacobi[key] - ordered[key]) <= METRIC_POINT_TOL:
            bad.append(f"{key}: Jacobi {jacobi[key]:.3f} vs ordered {ordered[key]:.3f}")
        if key.startswith("J1_") and not abs(jacobi[key] - ordered[key]) <= ONE_SAMPLE_MS + 1e-9:
            bad.append(f"{key}: Jacobi {jacobi[key]:.4f} ms vs ordered {ordered[key]:.4f} ms")
    assert not bad, f"{record}:\n" + "\n".join(bad)


# --------------------------------------------------------------------------- 6. integer-nanosecond steps
class LoggedSlave:
    """One FMU of dist/ instantiated with fmpy and a logger that keeps every message (fmpy's C proxy formats
    the variadic arguments)."""

    def __init__(self, dist: Path, identifier: str, tmp: Path):
        from ctypes import byref
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
        from fmpy.logging import addLoggerProxy

        path = Path(dist) / f"{identifier}.fmu"
        self.md = read_model_description(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.messages = []

        def logger(_env, _instance, status, _category, message):
            text = message.decode(errors="replace") if isinstance(message, bytes) else str(message)
            self.messages.append((status, text))

        self._logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self.callbacks))
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path), unzipdir=str(tmp / identifier)),
                               modelIdentifier=identifier, instanceName=identifier)
        self.slave.instantiate(callbacks=self.callbacks, loggingOn=True)

    def set(self, values: dict):
        for name, value in values.items():
            v = self.vars[name]
            if v.type == "String":
                self.slave.setString([v.valueReference], [value])
            else:
                self.slave.setReal([v.valueReference], [value])

    def read(self):
        return self.slave.getReal([v.valueReference for v in self.outputs])

    def close(self):
        from fmpy.fmi1 import FMICallException

        try:
            self.slave.terminate()
        except FMICallException:
            pass
        self.slave.freeInstance()


# Each FMU's inputs at sample k: deterministic sequences in the ranges the benchmark produces.
def _inputs(identifier: str, k: int) -> dict:
    s = math.sin(0.05 * k)
    if identifier == "marths_controller":
        return {"x_target_1": 2.0 * s, "x_target_2": -1.5 * s, "x_meas_1": 1.9 * s, "x_meas_2": -1.4 * s}
    if identifier == "marths_plant":
        return {"u_1": 2.0 * s, "u_2": -1.5 * s}
    return {"f_x": 400.0 * s, "m_j7": 50.0 * s, "m_j6": -30.0 * s}


PARAMETERS = {"marths_structure": {"ground_motion": "el-centro", "ground_motion_scale": 0.4}}


def _drive(dist, identifier, tmp, steps):
    """Outputs after each (t, h, samples, set_inputs) step: before a step with set_inputs the inputs of the
    sample index reached so far are set; without, the FMU holds the inputs it has (FMI inputs keep their
    values until set again)."""
    fmu = LoggedSlave(dist, identifier, tmp)
    rows, sample = [], 0
    try:
        fmu.slave.setupExperiment(startTime=0.0)
        fmu.set(PARAMETERS.get(identifier, {}))
        fmu.slave.enterInitializationMode()
        fmu.slave.exitInitializationMode()
        for t, h, samples, set_inputs in steps:
            if set_inputs:
                fmu.set(_inputs(identifier, sample))
            fmu.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            sample += samples
            rows.append(fmu.read())
    finally:
        fmu.close()
    return np.array(rows), fmu.messages


def _libcosim_times(n: int):
    """libcosim's arguments of fmi2DoStep: t_k = k 976562 ns and h = t_k+1 - t_k, both as doubles."""
    t = [k * tp.LIBCOSIM_STEP_NS / 1e9 for k in range(n + 1)]
    return [(t[k], t[k + 1] - t[k], 1, True) for k in range(n)]


IDENTIFIERS = ["marths_controller", "marths_plant", "marths_structure"]


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_fmu_accepts_integer_nanosecond_steps(dist, tmp_path, identifier):
    n = 4096
    a, _ = _drive(dist, identifier, tmp_path / "a", [(k * DT, DT, 1, True) for k in range(n)])
    b, logs = _drive(dist, identifier, tmp_path / "b", _libcosim_times(n))
    assert np.all(np.isfinite(a)) and np.max(np.abs(a)) > 0
    np.testing.assert_array_equal(a, b, err_msg=f"{identifier}: 976562e-9 s steps differ from 1/1024 s steps")


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_fmu_step_of_two_samples_and_other_steps(dist, tmp_path, identifier):
    """h = 2/1024 s runs two samples with held inputs; any other step works if the FMU declares
    canHandleVariableCommunicationStepSize, and is refused with fmi2Error at the first doStep if not."""
    from fmpy.fmi1 import FMICallException

    n = 256
    # Two steps of 1/1024 s, the inputs set before the first only (held through the second), against one
    # step of 2/1024 s.
    held = []
    for k in range(n):
        held += [(2 * k * DT, DT, 1, True), ((2 * k + 1) * DT, DT, 1, False)]
    a, _ = _drive(dist, identifier, tmp_path / "a", held)
    b, _ = _drive(dist, identifier, tmp_path / "b", [(2 * k * DT, 2 * DT, 2, True) for k in range(n)])
    np.testing.assert_array_equal(a[1::2], b, err_msg=f"{identifier}: a step of 2/1024 s is not two samples")

    variable = LoggedSlave(dist, identifier, tmp_path / "md").md.coSimulation.canHandleVariableCommunicationStepSize
    if variable:
        c, _ = _drive(dist, identifier, tmp_path / "c", [(0.0, 0.7 * DT, 1, True)])
        assert np.all(np.isfinite(c))
    else:
        with pytest.raises(FMICallException):
            _drive(dist, identifier, tmp_path / "c", [(0.0, 0.7 * DT, 1, True)])


# --------------------------------------------------------------------------- 7. no fmi2OK with NaN
def test_plant_never_returns_ok_with_non_finite_outputs(dist, tmp_path):
    """Opposite commands of 200 mm drive the coupler out of its kinematic range (NaN after some 86 steps, with
    fmi2OK, before the fix). Every doStep and getReal that returns fmi2OK must give finite outputs; the call
    that cannot returns fmi2Error, and the log names the variable and the reason."""
    from fmpy.fmi1 import FMICallException

    plant = LoggedSlave(dist, "marths_plant", tmp_path)
    failed_at = None
    try:
        plant.slave.setupExperiment(startTime=0.0)
        plant.slave.enterInitializationMode()
        plant.slave.exitInitializationMode()
        plant.set({"u_1": 200.0, "u_2": -200.0})
        for k in range(2000):
            try:
                plant.slave.doStep(currentCommunicationPoint=k * DT, communicationStepSize=DT)
                values = plant.read()
            except FMICallException as e:
                failed_at = (k, str(e))
                break
            bad = [v.name for v, x in zip(plant.outputs, values) if not math.isfinite(x)]
            assert not bad, f"step {k}: fmi2OK with non-finite {bad}"
    finally:
        plant.close()
    assert failed_at is not None, "opposite commands of 200 mm for 2000 steps never left the kinematic range: " \
                                  "the scenario no longer tests anything"
    errors = "\n".join(text for status, text in plant.messages if status >= 3)
    assert re.search(r"\b(x_est|theta_est|f_x|m_j7|m_j6)\b", errors), f"the error log names no variable:\n{errors}"
    assert "kinematic" in errors.lower(), f"the error log gives no reason:\n{errors}"
