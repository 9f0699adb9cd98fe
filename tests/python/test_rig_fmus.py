"""The FMUs, tracking system and report that `marths design --plant RIG.toml --out DIR` writes for each
example rig (data/rigs/*.toml), checked outside the Rust master:

1. every file is written, and nothing is when the rig file is bad;
2. each generated FMU passes fmpy's model-description validation, names its rig in its documentation, and
   reports (through fmpy) the gamma_min, gamma and delays of design.json;
3. the tracking run of DIR/tracking.ssp in an fmpy master written here (target -> controller -> plant, the
   documented order), equal bit for bit to `marths run --tracking --system DIR/tracking.ssp`; on the nominal
   plant RCHP's J1 is within one sample of zero on every actuator (tests/python/oracle_metrics.py's
   cross-correlation);
4. the benchmark's rig (data/rigs/marths.toml): its generated controller, put in place of marths_controller in
   dist/benchmark.ssp, gives the same results, bit for bit, as marths_controller on the three records with
   RCHP, H-infinity and LQG;
5. libcosim runs a generated DIR/tracking.ssp as written, equal to `marths run --jacobi` to 1e-9.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

import oracle_metrics as m
import third_party as tp

REPO = Path(__file__).resolve().parents[2]
RIGS = ["marths", "single", "three", "identified"]
DT = 1.0 / 1024.0


def _design(marths_bin: Path, rig: str, out: Path, *args):
    return subprocess.run([str(marths_bin), "design", "--plant", str(REPO / "data" / "rigs" / f"{rig}.toml"),
                           "--out", str(out), *args], capture_output=True, text=True, cwd=REPO, timeout=600)


@pytest.fixture(scope="session")
def rig_dirs(marths_bin, tmp_path_factory) -> dict:
    dirs = {}
    for rig in RIGS:
        out = tmp_path_factory.mktemp(f"rig_{rig}")
        proc = _design(marths_bin, rig, out)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        dirs[rig] = out
    return dirs


def _rig(rig: str) -> dict:
    return tomllib.loads((REPO / "data" / "rigs" / f"{rig}.toml").read_text())


@pytest.mark.parametrize("rig", RIGS)
def test_design_writes_every_file(rig_dirs, rig):
    d = rig_dirs[rig]
    for name in [f"{rig}_controller.fmu", f"{rig}_plant.fmu", f"{rig}_target.fmu", "tracking.ssp", "design.json",
                 "report.md", "figures/singular_values.png", "figures/closed_loop.png", "figures/step_responses.png"]:
        assert (d / name).is_file(), name
    assert not list(d.glob(".*partial*")), "a staging folder was left behind"
    design = json.loads((d / "design.json").read_text())
    report = (d / "report.md").read_text()
    assert f"{design['gamma_min']:.5f}" in report
    for name in ["singular_values.png", "closed_loop.png", "step_responses.png"]:
        assert f"(figures/{name})" in report


def test_a_bad_rig_file_writes_nothing(marths_bin, tmp_path):
    bad = tmp_path / "bad.toml"
    text = (REPO / "data" / "rigs" / "single.toml").read_text().replace("actuators = 1", "actuators = 9")
    bad.write_text(text)
    out = tmp_path / "out"
    proc = subprocess.run([str(marths_bin), "design", "--plant", str(bad), "--out", str(out)],
                          capture_output=True, text=True, cwd=REPO)
    assert proc.returncode != 0
    assert "actuators" in proc.stderr and "bad.toml" in proc.stderr, proc.stderr
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("rig", RIGS)
def test_generated_fmus_are_valid_name_their_rig_and_report_the_design(rig_dirs, rig):
    d = rig_dirs[rig]
    n = _rig(rig)["actuators"]
    design = json.loads((d / "design.json").read_text())
    for kind in ["controller", "plant", "target"]:
        fmu = d / f"{rig}_{kind}.fmu"
        from fmpy.validation import validate_fmu

        assert validate_fmu(str(fmu)) == [], kind
        md = read_model_description(str(fmu), validate=True)
        names = {v.name for v in md.modelVariables}
        expected = {"controller": ["x_target_", "x_meas_", "u_"], "plant": ["u_", "x_meas_"],
                    "target": ["x_target_"]}[kind]
        for prefix in expected:
            assert {f"{prefix}{i}" for i in range(1, n + 1)} <= names, (kind, prefix)
            assert f"{prefix}{n + 1}" not in names
        with zipfile.ZipFile(fmu) as z:
            shipped = tomllib.loads(z.read("resources/rig.toml").decode())
            doc = z.read("documentation/index.html").decode()
        # The rig file as given, with the weights the default rule chose written out (the same on every
        # platform): those of design.json, to the bit.
        given = _rig(rig)
        chosen = shipped.pop("design")
        assert chosen.pop("w1") == design["weights"]["w1"] and chosen.pop("w2") == design["weights"]["w2"]
        assert chosen == {k: v for k, v in given.get("design", {}).items() if k not in ("w1", "w2")}
        assert shipped == {k: v for k, v in given.items() if k != "design"}
        assert f"<b>{_rig(rig)['name']}</b>" in doc
    # The controller's calculated parameters, read through fmpy, are design.json's.
    fmu = d / f"{rig}_controller.fmu"
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(str(fmu))
    try:
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="c")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        names = ["gamma_min", "gamma"] + [f"tau_{i}" for i in range(1, n + 1)]
        got = s.getReal([vr[k] for k in names])
        want = [design["gamma_min"], design["gamma"], *design["delay_s"]]
        np.testing.assert_allclose(got, want, rtol=1e-12)
        s.terminate()
        s.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)


def _fmpy_tracking(ssp: Path, points: int, work: Path) -> dict:
    """The tracking system of `ssp` coupled here with fmpy: at each point t_k, target and plant outputs are
    read, the controller gets x_target (target) and x_meas (plant) and publishes u, the plant gets u; every
    Real output is recorded; then each instance steps (target, controller, plant)."""
    with zipfile.ZipFile(ssp) as z:
        z.extractall(work)
    import xml.etree.ElementTree as ET
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    root = ET.parse(work / "SystemStructure.ssd").getroot()
    inst = {}
    for c in root.iter(f"{{{ns['ssd']}}}Component"):
        fmu = work / c.get("source")
        md = read_model_description(str(fmu))
        unz = extract(str(fmu), str(work / c.get("name")))
        s = FMU2Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=c.get("name"))
        params = {}
        for p in c.iter(f"{{{ns['ssv']}}}Parameter"):
            for kind in ("Real", "Integer", "Boolean", "String"):
                e = p.find(f"ssv:{kind}", ns)
                if e is not None:
                    params[p.get("name")] = (kind, e.get("value"))
        inst[c.get("name")] = dict(slave=s, md=md, vr={v.name: v.valueReference for v in md.modelVariables},
                                   outputs=[v for v in md.modelVariables if v.causality == "output"],
                                   params=params)
    conns = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.iter(f"{{{ns['ssd']}}}Connection")]
    for name, i in inst.items():
        s = i["slave"]
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        for pname, (kind, text) in i["params"].items():
            vr = [i["vr"][pname]]
            if kind == "Real":
                s.setReal(vr, [float(text)])
            elif kind == "Integer":
                s.setInteger(vr, [int(text)])
            elif kind == "Boolean":
                s.setBoolean(vr, [text == "true"])
            else:
                s.setString(vr, [text])
        s.enterInitializationMode()
    for i in inst.values():
        i["slave"].exitInitializationMode()
    values = {}

    def read(name):
        i = inst[name]
        out = i["slave"].getReal([v.valueReference for v in i["outputs"]])
        for v, x in zip(i["outputs"], out):
            values[(name, v.name)] = x

    def write(name):
        i = inst[name]
        pairs = [(i["vr"][dv], values[(se, sc)]) for se, sc, de, dv in conns if de == name]
        i["slave"].setReal([p[0] for p in pairs], [p[1] for p in pairs])

    order = ["target", "controller", "plant"]
    rec = {f"{n}.{v.name}": [] for n in order for v in inst[n]["outputs"]}
    for k in range(points):
        if k > 0:
            write("plant")
            for n in order:
                inst[n]["slave"].doStep((k - 1) * DT, DT)
        read("target")
        read("plant")
        write("controller")
        read("controller")
        write("plant")
        read("plant")
        for n in order:
            for v in inst[n]["outputs"]:
                rec[f"{n}.{v.name}"].append(values[(n, v.name)])
    for i in inst.values():
        i["slave"].terminate()
        i["slave"].freeInstance()
    return {k: np.array(v) for k, v in rec.items()}


# The signal each rig tracks here: Kobe, as the shipped tracking system; for the three coupled actuators the
# chirp, whose channels are a quarter period apart. Under Kobe, actuators 1 and 3 get the same target and 2 a
# correlated one, and the closed loop's interaction (|T_ij| up to 0.12, vanishing at DC: a derivative-like
# lead) moves each measurement 2-4 samples ahead of its target (docs/rig-file.md, "What a rig file cannot
# express yet"); the per-actuator extrapolation does not see it.
SIGNALS = {"marths": "kobe", "single": "kobe", "three": "chirp", "identified": "kobe"}


def _with_signal(ssp: Path, signal: str, out: Path) -> Path:
    return ssp if signal == "kobe" else tp.with_parameter(ssp, out, "target", "signal", signal)


@pytest.mark.parametrize("rig", RIGS)
def test_tracking_in_fmpy_equals_marths_and_rchp_removes_the_delay(rig_dirs, marths_bin, tmp_path, rig):
    d = rig_dirs[rig]
    n = _rig(rig)["actuators"]
    duration = 20.0
    points = round(duration / DT) + 1
    ssp = _with_signal(d / "tracking.ssp", SIGNALS[rig], tmp_path / "tracking.ssp")
    ours = tp.marths_run(marths_bin, ssp, tmp_path / "marths", "--tracking", "--duration", repr(duration))
    theirs = _fmpy_tracking(ssp, points, tmp_path / "fmpy")
    for i in range(1, n + 1):
        for col in [f"controller.u_{i}", f"plant.x_meas_{i}", f"target.x_target_{i}"]:
            np.testing.assert_array_equal(theirs[col], ours["columns"][col][:points], err_msg=col)
        j1 = m.delay_ms(theirs[f"target.x_target_{i}"], theirs[f"plant.x_meas_{i}"])
        assert abs(j1) <= 1000.0 * DT + 1e-9, f"{rig} actuator {i}: J1 = {j1} ms"
        assert ours["metrics"]["metrics"][f"J1_{i}"] == pytest.approx(j1, abs=1e-9)
    assert f"J1_{n + 1}" not in ours["metrics"]["metrics"]


@pytest.fixture(scope="session")
def benchmark_with_rig_controller(rig_dirs, dist, tmp_path_factory) -> Path:
    """dist/benchmark.ssp's system with the marths rig's generated controller in place of marths_controller."""
    work = tmp_path_factory.mktemp("benchmark_rig_controller")
    with zipfile.ZipFile(Path(dist) / "benchmark.ssp") as z:
        z.extractall(work)
    shutil.copy(rig_dirs["marths"] / "marths_controller.fmu", work / "resources" / "marths_controller.fmu")
    return work / "SystemStructure.ssd"


@pytest.mark.parametrize("record", ["el-centro", "kobe", "morgan-hill"])
@pytest.mark.parametrize("controller", ["rchp", "hinf", "lqg"])
def test_the_benchmark_rig_controller_is_marths_controller_bit_for_bit(benchmark_with_rig_controller, dist,
                                                                        marths_bin, tmp_path, record, controller):
    args = ("--record", record, "--controller", controller, "--duration", "15")
    ours = tp.marths_run(marths_bin, benchmark_with_rig_controller, tmp_path / "rig", *args)
    theirs = tp.marths_run(marths_bin, Path(dist) / "benchmark.ssp", tmp_path / "dist", *args)
    assert ours["header"] == theirs["header"]
    for name in ours["header"]:
        np.testing.assert_array_equal(ours["columns"][name], theirs["columns"][name], err_msg=name)


@pytest.mark.parametrize("rig", ["single", "three"])
def test_libcosim_runs_a_generated_tracking_system_like_marths_jacobi(rig_dirs, marths_bin, tmp_path, rig):
    ssp = rig_dirs[rig] / "tracking.ssp"
    until = 5.0
    lc = tp.run_libcosim(ssp, tmp_path / "libcosim", until_s=until)
    assert lc["returncode"] == 0, lc["stderr"][-2000:]
    ours = tp.marths_run(marths_bin, ssp, tmp_path / "ours", "--tracking", "--jacobi", "--duration", repr(until))
    n = _rig(rig)["actuators"]
    names = [f"controller.u_{i}" for i in range(1, n + 1)] + [f"plant.x_meas_{i}" for i in range(1, n + 1)]
    rows = min(len(lc["columns"][names[0]]), len(ours["columns"][names[0]]))
    assert rows >= round(until / DT)
    problems = tp.compare_columns(ours["columns"], lc["columns"], names, rows, 1e-9)
    assert not problems, problems


@pytest.mark.parametrize("kind", ["controller", "plant"])
def test_generated_fmus_pass_the_conformance_suite(rig_dirs, tmp_path, kind):
    """tests/python/conformance_lib.py's cases (every call where it is not allowed, bad arguments and values,
    a valid sequence afterwards) on the three-actuator rig's controller and virtual rig, with the other
    loaded beside it."""
    import conformance_lib as cl

    d = rig_dirs["three"]
    other = "plant" if kind == "controller" else "controller"
    s = cl.run_suite(f"rig_{kind}", d / f"three_{kind}.fmu", d / f"three_{other}.fmu", tmp_path / "events.jsonl",
                     hang_s=2.0)
    assert s["crashes"] == 0 and s["hangs"] == 0, s
    assert s["invalid_calls_rejected"] == s["invalid_calls"], s["failures"][:12]
    assert not s["failures"], s["failures"][:12]
    assert s["calls_tried"] > 500


@pytest.mark.parametrize("rig", ["single", "three"])
def test_ecos_runs_a_generated_tracking_system_like_marths_jacobi(rig_dirs, marths_bin, tmp_path, rig):
    """Ecos (`ecos simulate --parameterSet default`) on DIR/tracking.ssp as written: no FMU failure, the
    parameter set applied, and every output that does not depend on the point's inputs (the targets, the
    measurements) as `marths run --jacobi` gives it, to the six decimals Ecos prints. The commands depend
    directly on the point's inputs, which Ecos sets before it records them: those are checked finite."""
    ssp = rig_dirs[rig] / "tracking.ssp"
    until = 5.0
    run = tp.run_ecos(ssp, tmp_path / "ecos", until)
    assert run["returncode"] == 0 and run["csv"].exists(), f"{run['cmd']}:\n{run['log'][-3000:]}"
    assert not tp.ecos_fmu_failures(run["log"]), tp.ecos_fmu_failures(run["log"])[:10]
    assert "Parameterset 'default' applied to 2 instances" in run["log"], run["log"][-3000:]
    ecos = tp.read_ecos_csv(run["csv"])
    ours = tp.marths_run(marths_bin, ssp, tmp_path / "ours", "--tracking", "--jacobi", "--duration", repr(until))
    n = _rig(rig)["actuators"]
    rows = len(ours["columns"]["time"])
    assert len(ecos["iterations"]) == rows
    for i in range(1, n + 1):
        for name in [f"target.x_target_{i}", f"plant.x_meas_{i}"]:
            want = [tp.ecos_text(x) for x in ours["columns"][name]]
            assert ecos[name] == want, name
        assert all(np.isfinite(float(x)) for x in ecos[f"controller.u_{i}"])
    assert set(ecos["controller.mode"]) == {"2"}
