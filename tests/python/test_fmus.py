"""Tests of the three FMI 2.0 Co-Simulation FMUs (dist/marths_{controller,plant,structure}.fmu) through fmpy.

Every number is compared with an independent computation written from the documents
(docs/benchmark.md, docs/interfaces.md and the FMI 2.0 standard) and the benchmark data in <repo>/data:
scipy/numpy step and zero-order-hold responses of the plant built here from the zpk data, a numpy Newmark
integration of the frame (tests/python/oracle_structure.py), the Python design oracle
(tests/python/oracle_design.py) and the paper's numbers. Nothing here calls the Rust code except through the
FMUs' C interface.

Timing convention (interfaces.md "One communication point"): an FMU's outputs at t_k are read after the inputs
of t_k are set and before fmi2DoStep(t_k, h). The hand-written loops (FMU2Slave) follow it exactly. fmpy's
simulate_fmu records the outputs right after each doStep, before it applies the next inputs: exact for the
plant (no feedthrough of u into x_meas) and for the structure driven by an internal record, and taken into
account where an input feeds through (see the pulse test).

Run: cd <repo> && MARTHS_DIST=$PWD/dist .venv/bin/python -m pytest tests/python/test_fmus.py -q
"""
from __future__ import annotations

import ctypes
import zipfile
from dataclasses import dataclass
from pathlib import Path

import fmpy
import numpy as np
import pytest
import scipy.signal
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2Error
from fmpy.model_description import read_model_description
from fmpy.validation import validate_fmu

import conformance_lib as cl
import oracle_structure as osr
from conformance_lib import FMI2_FUNCTIONS  # the 34 functions of FMI 2.0 (25 common + 9 co-simulation)

REPO = Path(__file__).resolve().parents[2]
CONST = osr.load_constants()
DT = 1.0 / 1024.0
KINDS = ("controller", "plant", "structure")

# --------------------------------------------------------------------------- tolerances (all named here)
PLANT_STEP_RTOL = 1e-6  # |x_meas - continuous step response| / peak, at the samples (ZOH is exact there)
PLANT_ZOH_RTOL = 1e-6  # |x_meas - own ZOH discretisation| / peak (sinusoid at 1/4096 s)
PLANT_STEADY_ABS = 1e-3  # mm per mm: steady states vs 0.864 / 0.140 / 0.131 / 0.926 (the rounded DC gains)
PLANT_DC_RTOL = 1e-9  # steady state after 3 s vs the exact DC gains; DC gains of sampled plants vs nominal
PLANT_PARAM_RTOL = 1e-12  # actual_* of the nominal plant vs the benchmark zpk data
STRUCTURE_RTOL = 1e-9  # |FMU - numpy Newmark| / peak of each output
COUPLER_ABS_MM = 1e-9  # x_target vs the coupler kinematics of (x, theta), mm
GAMMA_ABS = 5e-4  # gamma, gamma_min vs the paper's 2.2489 / 2.0445
TAU_REL = 0.03  # tau_i vs the paper's 4.4 ms / 5.45 ms
ETA_RTOL = 1e-9  # eta_i = tau_i / dt
ETA_PE_ABS = 5e-4  # eta_i with pe_delay = 4.4 / 5.45 ms vs 4.506 / 5.581
ORACLE_RTOL = 1e-8  # gamma_min, gamma, tau_i vs the independent Python design oracle
UNC_STD_REL = 0.15  # sample std over 200 seeds vs paper Table A1 (the std of a std over 200 samples is ~5 %)
# Means of the 10 independently perturbed roots vs nominal, in standard errors. 3 SE per comparison, widened to
# the Bonferroni bound for 10 simultaneous comparisons at a family-wise 1 % (z = 3.29): seeds 0..199 give
# 3.03 SE for the first H12/H22 pole, while 4,000 seeds show no bias (all |z| < 2.1).
UNC_MEAN_Z = 3.3
UNC_CORR_MAX = 0.28  # |correlation| of the standard normals between roots, 200 seeds (4 / sqrt(200))
NOISE_STD_REL = 0.02  # sample std of the noise vs 0.0123935 mm (~5 standard errors with 32,770 samples)
NOISE_MOMENT_SIGMAS = 5.0  # mean, cross-correlation and lag-1 autocorrelation of the noise, in standard errors
VOLTAGE_RTOL = 1e-12  # command voltage vs the benchmark formula
RECORD_ABS = 1e-12  # ag_applied vs scale * record interpolated at k dt, m/s^2
FRAME_NORMAL_ABS = 1e-9  # the normal of the frame pole's real part vs that of its imaginary part
VARIABLE_STEP_RTOL = 1e-9  # plant stepped with mixed step sizes vs the continuous step response
GAMMA_FACTOR_RTOL = 1e-12  # gamma vs gamma_factor * gamma_min


PLANT_OUTPUTS = ("x_meas_1", "x_meas_2", "x_act_est_1", "x_act_est_2", "x_est", "theta_est",
                 "f_x", "m_j7", "m_j6", "v_1", "v_2")
ACTUAL = ("actual_h11_gain", "actual_h21_gain", "actual_h12_gain", "actual_h22_gain",
          "actual_h1_zero_1", "actual_h1_zero_2", "actual_h1_pole_1", "actual_h1_pole_2",
          "actual_h12_zero", "actual_h22_zero", "actual_h2_pole_1", "actual_h2_pole_2",
          "actual_frame_pole_re", "actual_frame_pole_im")
STRUCTURE_OUTPUTS = ("x_target_1", "x_target_2", "x", "theta", "x2", "theta2", "x3", "theta3", "ag_applied")
CONTROLLER_OUTPUTS = ("u_1", "u_2", "x_hat_1", "x_hat_2")
CONTROLLER_DESIGN = ("gamma_min", "gamma", "tau_1", "tau_2", "eta_1", "eta_2")


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def fmus(dist) -> dict[str, Path]:
    return {kind: dist / f"marths_{kind}.fmu" for kind in KINDS}


@pytest.fixture(scope="session")
def mds(fmus):
    return {kind: read_model_description(str(path)) for kind, path in fmus.items()}


@pytest.fixture(scope="session")
def unzipped(fmus, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("fmus")
    return {kind: Path(fmpy.extract(str(path), unzipdir=str(root / kind))) for kind, path in fmus.items()}


@dataclass
class LogMessage:
    instance: str
    status: int
    category: str
    message: str


# fmpy's C logger proxy (addLoggerProxy) keeps the Python logger of the last call in one global, which every
# FMU logging through a proxied callback struct then calls, fmpy's own default one included. A LogCapture that
# was garbage-collected would leave that global dangling (a segfault at the next message of any instance), so
# every LogCapture is kept for the whole session.
_LOG_CAPTURES: list = []


class LogCapture:
    """fmi2CallbackFunctions whose logger records every message (fmpy's C proxy formats the varargs)."""

    def __init__(self):
        _LOG_CAPTURES.append(self)
        self.messages: list[LogMessage] = []

        def logger(_env, instance, status, category, message):
            dec = lambda b: b.decode("utf-8", "replace") if b else ""  # noqa: E731
            self.messages.append(LogMessage(dec(instance), status, dec(category), dec(message)))

        # the ctypes function objects live as long as the instances that use them
        self.callbacks, self._keep = cl.proxied_callbacks(logger)

    def errors_since(self, n: int) -> list[LogMessage]:
        return [m for m in self.messages[n:] if m.status == fmi2Error]


class Slave:
    """A thin wrapper of fmpy's FMU2Slave addressing variables by name; time kept as t0 + n h."""

    def __init__(self, md, unzipdir: Path, name: str = "instance", log: LogCapture | None = None,
                 logging_on: bool = False):
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.log = log
        self.logging_on = logging_on
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self._instantiate()
        self.t0 = 0.0
        self.n = 0
        self.h = DT

    def _instantiate(self):
        self.fmu.instantiate(callbacks=self.log.callbacks if self.log else None, loggingOn=self.logging_on)

    def reinstantiate(self):
        """fmi2FreeInstance + fmi2Instantiate on the loaded library (cheap re-instantiation)."""
        self.fmu.fmi2FreeInstance(self.fmu.component)
        self._instantiate()

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set(self, **values):
        for name, value in values.items():
            v = self.vars[name]
            if v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                self.fmu.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.fmu.setBoolean([v.valueReference], [bool(value)])
            elif v.type == "String":
                self.fmu.setString([v.valueReference], [str(value)])
            else:  # pragma: no cover
                raise TypeError(f"{name}: type {v.type}")

    def get(self, names) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr(n) for n in names]))

    def initialize(self, start_time: float = 0.0, h: float = DT, **params):
        self.fmu.setupExperiment(startTime=start_time)
        self.set(**params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.t0, self.n, self.h = start_time, 0, h

    @property
    def time(self) -> float:
        return self.t0 + self.n * self.h

    def step(self):
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=self.h)
        self.n += 1

    def run(self, n_steps: int, outputs, inputs=None, reads: int = 1) -> np.ndarray:
        """For k in 0..n-1: set inputs(k) (dict), read outputs (`reads` times, must agree), doStep."""
        rows = []
        for _ in range(n_steps):
            k = self.n
            if inputs is not None:
                self.set(**inputs(k))
            row = self.get(outputs)
            for _ in range(reads - 1):
                again = self.get(outputs)
                assert np.array_equal(row, again), f"outputs changed between reads at step {k}"
            rows.append(row)
            self.step()
        return np.array(rows)

    def close(self):
        try:
            self.fmu.terminate()
        except FMICallException:
            pass  # e.g. in state Error / Instantiated: fmi2FreeInstance is allowed anyway
        self.fmu.fmi2FreeInstance(self.fmu.component)
        self.fmu.freeLibrary()


@pytest.fixture
def open_slave(mds, unzipped):
    """Factory: open_slave(kind, name=..., log=...) -> Slave; all closed at the end of the test."""
    opened: list[Slave] = []

    def factory(kind: str, name: str = "instance", log: LogCapture | None = None, logging_on: bool = False):
        s = Slave(mds[kind], unzipped[kind], name=name, log=log, logging_on=logging_on)
        opened.append(s)
        return s

    yield factory
    for s in reversed(opened):
        s.close()


def simulate(fmus, kind, stop_time, output, h=DT, start_values=None, inputs=None):
    return fmpy.simulate_fmu(str(fmus[kind]), fmi_type="CoSimulation", start_time=0.0, stop_time=stop_time,
                             output_interval=h, start_values=start_values or {}, input=inputs, output=list(output))


def input_table(t: np.ndarray, **signals) -> np.ndarray:
    """A structured input array for simulate_fmu, sampled at the communication points (exact there)."""
    dtype = [("time", np.float64)] + [(name, np.float64) for name in signals]
    table = np.zeros(t.size, dtype=dtype)
    table["time"] = t
    for name, values in signals.items():
        table[name] = np.broadcast_to(values, t.shape)
    return table


def rel_err(actual, expected) -> float:
    expected = np.asarray(expected)
    return float(np.max(np.abs(np.asarray(actual) - expected)) / np.max(np.abs(expected)))


# --------------------------------------------------------------------------- plant oracle (from the zpk data)
ENTRIES = ("H11", "H21", "H12", "H22")
ENTRY_IO = {"H11": (0, 0), "H21": (1, 0), "H12": (0, 1), "H22": (1, 1)}  # (output, input), 0-based


def nominal_zpk() -> dict:
    z = CONST["plant_nominal_zpk"]
    frame = [complex(re, im) for re, im in z["frame_poles"]]
    out = {}
    for name in ENTRIES:
        e = z[name]
        poles = []
        for p in e["poles"]:
            poles += frame if p == "frame_poles" else [complex(p)]
        out[name] = (np.array(e["zeros"], dtype=complex), np.array(poles), float(e["gain"]))
    return out


def zpk_from_actual(a: dict) -> dict:
    frame = [complex(a["actual_frame_pole_re"], a["actual_frame_pole_im"]),
             complex(a["actual_frame_pole_re"], -a["actual_frame_pole_im"])]
    h1_z = np.array([a["actual_h1_zero_1"], a["actual_h1_zero_2"]], dtype=complex)
    h1_p = np.array([a["actual_h1_pole_1"], a["actual_h1_pole_2"], *frame])
    h2_p = np.array([a["actual_h2_pole_1"], a["actual_h2_pole_2"], *frame])
    return {
        "H11": (h1_z, h1_p, a["actual_h11_gain"]),
        "H21": (h1_z, h1_p, a["actual_h21_gain"]),
        "H12": (np.array([a["actual_h12_zero"]], dtype=complex), h2_p, a["actual_h12_gain"]),
        "H22": (np.array([a["actual_h22_zero"]], dtype=complex), h2_p, a["actual_h22_gain"]),
    }


def dc_gain(z, p, k) -> float:
    """H(0) = k prod(-z) / prod(-p)."""
    return float((k * np.prod(-np.asarray(z)) / np.prod(-np.asarray(p))).real)


def plant_state_space(zpk: dict):
    """2x2 realisation: one controllable-form block per entry (scipy.signal.zpk2ss), stacked."""
    blocks = [scipy.signal.zpk2ss(*zpk[name]) for name in ENTRIES]
    n = sum(b[0].shape[0] for b in blocks)
    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    C = np.zeros((2, n))
    i = 0
    for name, (a, b, c, d) in zip(ENTRIES, blocks):
        assert np.all(d == 0), "strictly proper"
        m = a.shape[0]
        out, inp = ENTRY_IO[name]
        A[i:i + m, i:i + m] = a
        B[i:i + m, inp] = b[:, 0]
        C[out, i:i + m] = c[0]
        i += m
    return A, B, C, np.zeros((2, 2))


def zoh_response(zpk: dict, u: np.ndarray, h: float) -> np.ndarray:
    """y_k = C x_k, x_{k+1} = Ad x_k + Bd u_k (exact ZOH of the own realisation), x_0 = 0."""
    ad, bd, cd, dd, _ = scipy.signal.cont2discrete(plant_state_space(zpk), h, method="zoh")
    x = np.zeros(ad.shape[0])
    y = np.zeros((u.shape[0], 2))
    for k in range(u.shape[0]):
        y[k] = cd @ x
        x = ad @ x + bd @ u[k]
    return y


def actual_dict(values) -> dict:
    return dict(zip(ACTUAL, [float(v) for v in values]))


# =========================================================================== 1. packaging
@pytest.mark.parametrize("kind", KINDS)
def test_validate_fmu_reports_no_problem(fmus, kind):
    problems = validate_fmu(str(fmus[kind]))
    assert problems == [], f"fmpy.validation.validate_fmu({fmus[kind].name}): {problems}"


@pytest.mark.parametrize("kind", KINDS)
def test_zip_layout(fmus, mds, kind):
    ident = mds[kind].coSimulation.modelIdentifier
    assert ident == f"marths_{kind}"
    with zipfile.ZipFile(fmus[kind]) as z:
        names = z.namelist()
        for n in names:
            assert "\\" not in n and not n.startswith(("/", "./")) and "/./" not in n, f"bad zip entry name {n!r}"
        assert "modelDescription.xml" in names, names
        assert f"binaries/linux64/{ident}.so" in names, names
        assert "documentation/index.html" in names, names
        # the benchmark data's MIT notice goes with every FMU (each embeds data derived from it)
        assert z.read("documentation/licenses/benchmark-data.txt") == (REPO / "data" / "LICENSE").read_bytes()
        # binaries/win64 is there when scripts/win64/build.sh ran (checked in test_windows.py)
        platforms = {f"binaries/linux64/{ident}.so", f"binaries/win64/{ident}.dll"}
        assert not [n for n in names if n.startswith("binaries/") and n not in platforms
                    and not n.endswith("/")], f"unexpected binaries: {names}"
        # the packaged model description is the one in the repository
        assert z.read("modelDescription.xml") == (REPO / "modelDescription" / f"{ident}.xml").read_bytes()
        if kind == "structure":
            csvs = sorted(n for n in names if n.startswith("resources/ground_motions/") and n.endswith(".csv"))
            assert [Path(n).name for n in csvs] == sorted(osr.RECORD_FILES.values()), csvs
            for n in csvs:
                assert z.read(n) == (osr.DATA / "ground_motions" / Path(n).name).read_bytes(), \
                    f"{n} differs from data/ground_motions"


@pytest.mark.parametrize("kind", KINDS)
def test_documentation_describes_every_variable(fmus, mds, kind):
    """documentation/index.html (what a tool's user sees) is an HTML5 document (html5lib's strict parser finds no
    error) with a stylesheet and a contents list, says what the FMU models and how to connect it, and has one row
    per variable of the model description with the same causality, unit and range, in one table per causality
    (parameters, calculated parameters, inputs, outputs, locals), each in the model description's order."""
    import html as html_lib
    import re

    import html5lib

    with zipfile.ZipFile(fmus[kind]) as z:
        page = z.read("documentation/index.html").decode("utf-8")
    html5lib.HTMLParser(strict=True).parse(page)  # raises on any parse error
    assert page.startswith("<!DOCTYPE html>") and "<style>" in page
    assert '<h2 id="what-it-models">What it models</h2>' in page
    assert '<h2 id="how-to-connect-it">How to connect it</h2>' in page
    nav = page.split("<nav>", 1)[1].split("</nav>", 1)[0]
    for anchor in re.findall(r'href="#([^"]+)"', nav):
        assert f'id="{anchor}"' in page, f"contents link #{anchor} has no target"
    rows, order = {}, []
    variables = page.split('<h2 id="variables">Variables</h2>', 1)[1]
    for cells in re.findall(r"<tr><td><code>(.*?)</code></td><td>(.*?)</td></tr>", variables):
        name, rest = cells
        rows[html_lib.unescape(name)] = [html_lib.unescape(c) for c in rest.split("</td><td>")]
        order.append(html_lib.unescape(name))
    groups = ["parameter", "calculatedParameter", "input", "output", "local"]
    md_vars = mds[kind].modelVariables
    assert order == [v.name for g in groups for v in md_vars if v.causality == g]
    assert sorted(rows) == sorted(v.name for v in md_vars)
    for v in mds[kind].modelVariables:
        causality, _variability, _type, _start, unit, value_range, meaning, _deps = rows[v.name]
        assert causality == v.causality, v.name
        assert unit == (v.unit or ""), v.name
        if v.type == "Integer" and v.min is not None:
            assert value_range == f"[{v.min}, {v.max}]", v.name
        assert meaning == (v.description or ""), v.name


@pytest.mark.parametrize("kind", KINDS)
def test_shared_library_exports_all_34_fmi2_functions(unzipped, mds, kind):
    assert len(set(FMI2_FUNCTIONS)) == 34
    ident = mds[kind].coSimulation.modelIdentifier
    lib = ctypes.CDLL(str(unzipped[kind] / "binaries" / "linux64" / f"{ident}.so"))
    missing = [f for f in FMI2_FUNCTIONS if not hasattr(lib, f)]
    assert not missing, f"{ident}.so does not export {missing}"
    lib.fmi2GetVersion.restype = ctypes.c_char_p
    lib.fmi2GetTypesPlatform.restype = ctypes.c_char_p
    assert lib.fmi2GetVersion() == b"2.0"
    assert lib.fmi2GetTypesPlatform() == b"default"


# =========================================================================== 2a. plant alone
def test_plant_nominal_parameters_are_the_benchmark(fmus):
    res = simulate(fmus, "plant", DT, ACTUAL, start_values={"noise": False})
    a = actual_dict([res[n][0] for n in ACTUAL])
    got, exp = zpk_from_actual(a), nominal_zpk()
    for name in ENTRIES:
        for g, e in zip(got[name], exp[name]):
            np.testing.assert_allclose(np.sort_complex(np.atleast_1d(g)), np.sort_complex(np.atleast_1d(e)),
                                       rtol=PLANT_PARAM_RTOL, err_msg=f"{name}: actual_* vs benchmark zpk")
        # the oracle's DC gain formula against the benchmark's own DC gains
        i, j = ENTRY_IO[name]
        assert dc_gain(*exp[name]) == pytest.approx(CONST["plant_nominal_zpk"]["dc_gain"][i][j],
                                                    rel=PLANT_DC_RTOL)


STEADY_STATES = {0: (0.864, 0.140), 1: (0.131, 0.926)}  # docs/benchmark.md "Control plant": x_meas per unit u_1, u_2


@pytest.mark.parametrize("inp", [0, 1], ids=["u_1", "u_2"])
def test_plant_unit_step_matches_continuous_step_response(fmus, inp):
    stop = 3.0
    t = np.array([0.0, stop])
    u = {"u_1": 1.0 if inp == 0 else 0.0, "u_2": 1.0 if inp == 1 else 0.0}
    res = simulate(fmus, "plant", stop, ("x_meas_1", "x_meas_2"), start_values={"noise": False},
                   inputs=input_table(t, **u))
    tt = res["time"]
    np.testing.assert_allclose(tt, np.arange(tt.size) * DT, rtol=0, atol=1e-12)
    assert tt.size == round(stop / DT) + 1
    zpk = nominal_zpk()
    for out in (0, 1):
        name = {(0, 0): "H11", (1, 0): "H21", (0, 1): "H12", (1, 1): "H22"}[(out, inp)]
        _, y = scipy.signal.step(scipy.signal.ZerosPolesGain(*zpk[name]), T=tt)
        got = res[f"x_meas_{out + 1}"]
        err = rel_err(got, y)
        assert err < PLANT_STEP_RTOL, f"{name}: step response error {err:.3e} of the peak > {PLANT_STEP_RTOL}"
        assert got[0] == 0.0, "x_meas(0) from rest without noise"
        assert abs(got[-1] - STEADY_STATES[inp][out]) < PLANT_STEADY_ABS, (name, got[-1])
        assert got[-1] == pytest.approx(dc_gain(*zpk[name]), rel=PLANT_DC_RTOL), (name, got[-1])


def test_plant_sinusoid_at_4096_hz_is_an_exact_zoh(fmus):
    h = 1.0 / 4096.0
    n = 4096
    t = np.arange(n + 1) * h
    u1 = 0.8 * np.sin(2 * np.pi * 7.0 * t)
    u2 = 0.5 * np.sin(2 * np.pi * 13.0 * t + 1.0)
    res = simulate(fmus, "plant", n * h, ("x_meas_1", "x_meas_2"), h=h, start_values={"noise": False},
                   inputs=input_table(t, u_1=u1, u_2=u2))
    assert res.size == n + 1
    y = zoh_response(nominal_zpk(), np.column_stack([u1, u2]), h)
    for i in range(2):
        err = rel_err(res[f"x_meas_{i + 1}"], y[:, i])
        assert err < PLANT_ZOH_RTOL, f"x_meas_{i + 1}: ZOH error {err:.3e} of the peak > {PLANT_ZOH_RTOL}"
    # the same input at 1/1024 s gives a different (coarser-held) response: the step size is really used
    y_coarse = zoh_response(nominal_zpk(), np.column_stack([u1[::4], u2[::4]]), DT)
    assert rel_err(res["x_meas_1"][::4], y_coarse[:, 0]) > 100 * PLANT_ZOH_RTOL


def test_uncertain_plant_response_matches_its_reported_parameters(fmus):
    n = 2048
    t = np.arange(n + 1) * DT
    u1 = np.sin(2 * np.pi * 3.0 * t) + 0.5 * (t > 0.3)
    u2 = 0.7 * np.sin(2 * np.pi * 11.0 * t)
    res = simulate(fmus, "plant", n * DT, ("x_meas_1", "x_meas_2") + ACTUAL,
                   start_values={"noise": False, "uncertain": True, "plant_seed": 17},
                   inputs=input_table(t, u_1=u1, u_2=u2))
    a = actual_dict([res[name][0] for name in ACTUAL])
    for name in ACTUAL:
        assert np.all(res[name] == res[name][0]), f"{name} is a fixed calculated parameter"
    assert a["actual_h11_gain"] != nominal_actual()["actual_h11_gain"], "seed 17 must perturb the plant"
    y = zoh_response(zpk_from_actual(a), np.column_stack([u1, u2]), DT)
    for i in range(2):
        err = rel_err(res[f"x_meas_{i + 1}"], y[:, i])
        assert err < PLANT_ZOH_RTOL, f"x_meas_{i + 1} vs the plant of actual_*: {err:.3e}"
    y_nom = zoh_response(nominal_zpk(), np.column_stack([u1, u2]), DT)
    assert rel_err(res["x_meas_1"], y_nom[:, 0]) > 1e3 * PLANT_ZOH_RTOL, "the sampled plant must differ"


def test_plant_command_voltage(fmus):
    """V_i = u_i / (corr_i v2d_i) - const_i / v2d_i (docs/benchmark.md "Command voltage"), an algebraic output of the input."""
    n = 64
    t = np.arange(n + 1) * DT
    u1 = 2.0 + np.zeros_like(t)
    u2 = -1.5 + np.zeros_like(t)
    res = simulate(fmus, "plant", n * DT, ("v_1", "v_2"), start_values={"noise": False},
                   inputs=input_table(t, u_1=u1, u_2=u2))
    v2d, const, corr = (7.4921, 7.3907), (0.0092, -0.0059), (1.053, 1.055)
    for i, u in enumerate((2.0, -1.5)):
        expected = u / (corr[i] * v2d[i]) - const[i] / v2d[i]
        np.testing.assert_allclose(res[f"v_{i + 1}"], expected, rtol=VOLTAGE_RTOL, err_msg=f"v_{i + 1}")


# =========================================================================== 2b. structure alone
def compare_structure(got: dict, expected: dict, what: str, mask=None):
    for name in osr.OUTPUT_NAMES:
        g = np.asarray(got[name])
        e = np.asarray(expected[name])
        peak = np.max(np.abs(e))
        assert peak > 0, f"{what}: {name} is identically zero in the oracle"
        if mask is not None:
            g, e = g[mask], e[mask]
        err = float(np.max(np.abs(g - e)) / peak)
        assert err < STRUCTURE_RTOL, f"{what}: {name} error {err:.3e} of the peak > {STRUCTURE_RTOL}"


def check_coupler(x_mm, theta, xt1, xt2):
    e1, e2 = osr.actuator_targets_mm(x_mm, theta, CONST)
    assert np.max(np.abs(xt1 - e1)) < COUPLER_ABS_MM
    assert np.max(np.abs(xt2 - e2)) < COUPLER_ABS_MM


PULSE = dict(start=10, length=20, amplitude=1.5)  # rectangular ag pulse (samples, samples, m/s^2)


def pulse_ag(n: int) -> np.ndarray:
    ag = np.zeros(n)
    ag[PULSE["start"]:PULSE["start"] + PULSE["length"]] = PULSE["amplitude"]
    return ag


def test_reference_frame_pulse_then_free_vibration(fmus, open_slave):
    n = 2048  # 2 s: 20 ms pulse, then free vibration
    ag = pulse_ag(n)
    ref = osr.reference_frame(CONST)
    expected = osr.outputs(osr.newmark(ref, osr.loads(ref, ag)))
    # (1) hand-written loop: inputs of t_k set, outputs of t_k read, doStep
    s = open_slave("structure", "ref")
    s.initialize(reference_model=True, ground_motion="")
    rows = s.run(n, STRUCTURE_OUTPUTS, inputs=lambda k: {"ag": ag[k]})
    got = {name: rows[:, i] for i, name in enumerate(STRUCTURE_OUTPUTS)}
    np.testing.assert_array_equal(got["ag_applied"], ag)
    compare_structure(got, expected, "pulse (FMU2Slave)")
    check_coupler(got["x"], got["theta"], got["x_target_1"], got["x_target_2"])
    free = np.arange(n) >= PULSE["start"] + PULSE["length"]
    assert np.max(np.abs(got["x"][free])) > 0.1 * np.max(np.abs(got["x"])), "free vibration after the pulse"
    # (2) fmpy.simulate_fmu with ag as input: it records after doStep with the previous input still set, so
    # compare the rows evaluated with the same ag as the committed step (all but the 2 rows at the pulse edges)
    t = np.arange(n) * DT
    res = simulate(fmus, "structure", (n - 1) * DT, STRUCTURE_OUTPUTS,
                   start_values={"reference_model": True, "ground_motion": ""}, inputs=input_table(t, ag=ag))
    assert res.size == n
    mask = res["ag_applied"] == ag
    assert np.count_nonzero(~mask) <= 2, np.flatnonzero(~mask)
    compare_structure(res, expected, "pulse (simulate_fmu)", mask=mask)


def test_reference_frame_el_centro(fmus):
    stop = 10.0
    res = simulate(fmus, "structure", stop, STRUCTURE_OUTPUTS,
                   start_values={"reference_model": True, "ground_motion": "el-centro", "ground_motion_scale": 0.4})
    n = res.size
    assert n == round(stop / DT) + 1
    ag = osr.sampled_record("el-centro", n, 0.4)
    np.testing.assert_allclose(res["ag_applied"], ag, rtol=0, atol=RECORD_ABS)
    ref = osr.reference_frame(CONST)
    compare_structure(res, osr.outputs(osr.newmark(ref, osr.loads(ref, ag))), "reference, El Centro 0.4")
    check_coupler(res["x"], res["theta"], res["x_target_1"], res["x_target_2"])
    # the substructure is a different frame: the comparison can tell them apart
    ns = osr.substructure_frame(CONST)
    assert rel_err(res["x"], osr.outputs(osr.newmark(ns, osr.loads(ns, ag)))["x"]) > 1e3 * STRUCTURE_RTOL


def test_substructure_el_centro_zero_force(fmus):
    stop = 10.0
    res = simulate(fmus, "structure", stop, STRUCTURE_OUTPUTS,
                   start_values={"reference_model": False, "ground_motion": "el-centro", "ground_motion_scale": 0.4})
    ag = osr.sampled_record("el-centro", res.size, 0.4)
    ns = osr.substructure_frame(CONST)
    compare_structure(res, osr.outputs(osr.newmark(ns, osr.loads(ns, ag))), "substructure, El Centro 0.4")


def force_inputs(n: int) -> dict[str, np.ndarray]:
    t = np.arange(n) * DT
    return {"f_x": 2.0e4 * np.sin(2 * np.pi * 3.0 * t),
            "m_j7": 3.0e3 * np.sin(2 * np.pi * 5.0 * t + 0.3),
            "m_j6": -2.0e3 * np.sin(2 * np.pi * 7.0 * t)}


def test_substructure_prescribed_forces_enter_with_a_minus_sign(open_slave):
    n = 2048
    f = force_inputs(n)
    s = open_slave("structure", "ns")
    s.initialize(reference_model=False, ground_motion="")
    rows = s.run(n, STRUCTURE_OUTPUTS, inputs=lambda k: {"ag": 0.0, **{key: v[k] for key, v in f.items()}})
    got = {name: rows[:, i] for i, name in enumerate(STRUCTURE_OUTPUTS)}
    ns = osr.substructure_frame(CONST)
    ag = np.zeros(n)
    compare_structure(got, osr.outputs(osr.newmark(ns, osr.loads(ns, ag, **f))), "NS with F (load -F)")
    # each force with the opposite sign would be far off: the sign of every entry is checked
    for key in f:
        flipped = dict(f, **{key: -f[key]})
        wrong = osr.outputs(osr.newmark(ns, osr.loads(ns, ag, **flipped)))
        errs = [rel_err(got[name], wrong[name]) for name in osr.OUTPUT_NAMES]
        assert max(errs) > 1e3 * STRUCTURE_RTOL, f"{key} with the opposite sign is indistinguishable"


def test_reference_model_ignores_force_inputs(open_slave):
    n = 512
    ag = pulse_ag(n)
    f = force_inputs(n)
    runs = []
    for with_force in (False, True):
        s = open_slave("structure", f"ref{int(with_force)}")
        s.initialize(reference_model=True, ground_motion="")
        inputs = (lambda k: {"ag": ag[k], **{key: v[k] for key, v in f.items()}}) if with_force \
            else (lambda k: {"ag": ag[k]})
        runs.append(s.run(n, STRUCTURE_OUTPUTS, inputs=inputs))
    np.testing.assert_array_equal(runs[0], runs[1])


# =========================================================================== 2c. controller alone
PAPER = dict(gamma=2.2489, gamma_min=2.0445, tau_1=4.4e-3, tau_2=5.45e-3)


def test_controller_design_numbers(fmus, oracle):
    res = simulate(fmus, "controller", DT, CONTROLLER_DESIGN)
    d = {name: float(res[name][0]) for name in CONTROLLER_DESIGN}
    for name in CONTROLLER_DESIGN:
        assert np.all(res[name] == d[name]), f"{name} must be constant"
    assert abs(d["gamma"] - PAPER["gamma"]) < GAMMA_ABS, d
    assert abs(d["gamma_min"] - PAPER["gamma_min"]) < GAMMA_ABS, d
    assert d["gamma"] == pytest.approx(1.1 * d["gamma_min"], rel=GAMMA_FACTOR_RTOL), "gamma = 1.1 gamma_min"
    assert d["tau_1"] == pytest.approx(PAPER["tau_1"], rel=TAU_REL), d
    assert d["tau_2"] == pytest.approx(PAPER["tau_2"], rel=TAU_REL), d
    assert d["eta_1"] == pytest.approx(d["tau_1"] * 1024.0, rel=ETA_RTOL)
    assert d["eta_2"] == pytest.approx(d["tau_2"] * 1024.0, rel=ETA_RTOL)
    # the independent Python design (oracle_design.py, numpy/scipy from the textbook formulas)
    assert d["gamma_min"] == pytest.approx(oracle["gamma_min"], rel=ORACLE_RTOL)
    assert d["gamma"] == pytest.approx(oracle["gamma"], rel=ORACLE_RTOL)
    assert d["tau_1"] == pytest.approx(oracle["closed_loop_delay_s"]["mean"][0], rel=ORACLE_RTOL)
    assert d["tau_2"] == pytest.approx(oracle["closed_loop_delay_s"]["mean"][1], rel=ORACLE_RTOL)


def test_controller_pe_delay_parameters_set_eta(fmus):
    res = simulate(fmus, "controller", DT, CONTROLLER_DESIGN,
                   start_values={"pe_delay_1": 0.0044, "pe_delay_2": 0.00545})
    eta1, eta2 = float(res["eta_1"][0]), float(res["eta_2"][0])
    assert abs(eta1 - 4.506) < ETA_PE_ABS and abs(eta2 - 5.581) < ETA_PE_ABS, (eta1, eta2)
    assert eta1 == pytest.approx(0.0044 * 1024.0, rel=ETA_RTOL)
    assert eta2 == pytest.approx(0.00545 * 1024.0, rel=ETA_RTOL)


def test_controller_open_loop_passes_target_exactly(fmus, open_slave):
    rng = np.random.default_rng(3)
    n = 300
    xt = rng.normal(size=(n, 2)) * 5.0
    xm = rng.normal(size=(n, 2))
    s = open_slave("controller", "open")
    s.initialize(mode=0)
    rows = s.run(n, CONTROLLER_OUTPUTS, inputs=lambda k: {"x_target_1": xt[k, 0], "x_target_2": xt[k, 1],
                                                          "x_meas_1": xm[k, 0], "x_meas_2": xm[k, 1]})
    np.testing.assert_array_equal(rows[:, 0:2], xt, err_msg="mode 0: u = x_target")
    np.testing.assert_array_equal(rows[:, 2:4], xm, err_msg="mode 0: x_hat = x_meas")
    # through simulate_fmu with a constant target
    t = np.array([0.0, 0.125])
    res = simulate(fmus, "controller", 0.125, ("u_1", "u_2"), start_values={"mode": 0},
                   inputs=input_table(t, x_target_1=1.25, x_target_2=-0.5, x_meas_1=0.0, x_meas_2=0.0))
    assert np.all(res["u_1"] == 1.25) and np.all(res["u_2"] == -0.5)


def _startup_peak(slave, target, mode: int, **params) -> float:
    """Peak |u| over the first second of the controller FMU closing the loop around the benchmark's
    nominal plant (scipy's zero-order hold of the oracle's realisation), both targets target(t)."""
    import oracle_design as od
    p = od.nominal_plant()
    a, b, c, _, _ = scipy.signal.cont2discrete((p.a, p.b, p.c, p.d), DT, method="zoh")
    slave.initialize(mode=mode, **params)
    x = np.zeros(a.shape[0])
    peak = 0.0
    for k in range(1024):
        y = c @ x
        r = target(k * DT)
        slave.set(x_target_1=r, x_target_2=r, x_meas_1=y[0], x_meas_2=y[1])
        u = slave.get(("u_1", "u_2"))
        peak = max(peak, float(np.max(np.abs(u))))
        slave.step()
        x = a @ x + b @ u
    return peak


@pytest.mark.parametrize("mode", [1, 2, 3])
def test_controller_starts_gently_on_targets_not_at_rest(open_slave, mode):
    """A 2 mm step at t = 0 and a 2 mm, 1 Hz sine starting at full speed: with the default
    startup_time the command stays within 1.25 times the target's size (docs/realizability.md);
    with startup_time = 0 the step meets the loop's high-frequency gain (more than 10 times)."""
    def step(t):
        return 2.0

    def sine(t):
        return 2.0 * np.sin(2 * np.pi * t)

    s = open_slave("controller", "gentle")
    for name, target in (("step", step), ("sine", sine)):
        peak = _startup_peak(s, target, mode)
        assert peak <= 1.25 * 2.0, f"mode {mode}, {name}: peak |u| {peak:.2f} mm"
        s.reinstantiate()
    kick = _startup_peak(s, step, mode, startup_time=0.0)
    assert kick > 10 * 2.0, f"mode {mode} without fade-in: peak |u| {kick:.2f} mm"


# =========================================================================== 3. uncertain plant, noise
N_SEEDS = 200
# paper Table A1 (one standard deviation of each perturbed root, rad/s)
TABLE_A1_STD = {
    "actual_h1_zero_1": 41.47, "actual_h1_zero_2": 31.10,
    "actual_h1_pole_1": 1.00, "actual_h1_pole_2": 15.08,
    "actual_h12_zero": 0.57, "actual_h22_zero": 0.94,
    "actual_h2_pole_1": 0.66, "actual_h2_pole_2": 3.49,
    "actual_frame_pole_re": 15.71, "actual_frame_pole_im": 19.79,
}
ROOT_NAMES = tuple(TABLE_A1_STD)
UNC_COEFF = {"actual_h1_zero_1": 0.055, "actual_h1_zero_2": 0.055, "actual_h1_pole_1": 0.06,
             "actual_h1_pole_2": 0.06, "actual_h12_zero": 0.03, "actual_h22_zero": 0.03,
             "actual_h2_pole_1": 0.03, "actual_h2_pole_2": 0.03, "actual_frame_pole_re": 0.05,
             "actual_frame_pole_im": 0.05}


def nominal_actual() -> dict:
    z = nominal_zpk()
    return {
        "actual_h11_gain": z["H11"][2], "actual_h21_gain": z["H21"][2],
        "actual_h12_gain": z["H12"][2], "actual_h22_gain": z["H22"][2],
        "actual_h1_zero_1": z["H11"][0][0].real, "actual_h1_zero_2": z["H11"][0][1].real,
        "actual_h1_pole_1": z["H11"][1][0].real, "actual_h1_pole_2": z["H11"][1][1].real,
        "actual_h12_zero": z["H12"][0][0].real, "actual_h22_zero": z["H22"][0][0].real,
        "actual_h2_pole_1": z["H12"][1][0].real, "actual_h2_pole_2": z["H12"][1][1].real,
        "actual_frame_pole_re": z["H11"][1][2].real, "actual_frame_pole_im": abs(z["H11"][1][2].imag),
    }


def sample_plants(slave: Slave, seeds) -> np.ndarray:
    """actual_* for each seed: one fmi2Instantiate per seed on the loaded library."""
    out = []
    for seed in seeds:
        slave.reinstantiate()
        slave.initialize(uncertain=True, plant_seed=int(seed), noise=False)
        out.append(slave.get(ACTUAL))
    return np.array(out)


@pytest.fixture(scope="module")
def uncertain_samples(mds, unzipped):
    s = Slave(mds["plant"], unzipped["plant"], name="seeds")
    try:
        samples = sample_plants(s, range(N_SEEDS))
        again = sample_plants(s, [0, 1, 57, 199])
    finally:
        s.close()
    return {"samples": samples, "again": again}


def test_uncertain_plant_standard_deviations_match_table_a1(uncertain_samples):
    x = uncertain_samples["samples"]
    bad = []
    for name, paper in TABLE_A1_STD.items():
        std = float(np.std(x[:, ACTUAL.index(name)], ddof=1))
        if abs(std / paper - 1) > UNC_STD_REL:
            bad.append(f"{name}: std {std:.4g} vs Table A1 {paper} ({100 * (std / paper - 1):+.1f} %)")
    assert not bad, f"beyond {100 * UNC_STD_REL:.0f} %: {bad}"


def test_uncertain_plant_means_are_nominal(uncertain_samples):
    x = uncertain_samples["samples"]
    nom = nominal_actual()
    bad = []
    for name in ROOT_NAMES:
        col = x[:, ACTUAL.index(name)]
        z = (col.mean() - nom[name]) / (col.std(ddof=1) / np.sqrt(col.size))
        if abs(z) > UNC_MEAN_Z:
            bad.append(f"{name}: mean {col.mean():.6g} vs nominal {nom[name]:.6g} ({z:+.2f} SE)")
    assert not bad, f"beyond {UNC_MEAN_Z} standard errors: {bad}"


def test_uncertain_plant_perturbation_structure(uncertain_samples):
    """p (1 + c n): one real n for the complex frame pole; independent normals for the other roots."""
    x = uncertain_samples["samples"]
    nom = nominal_actual()
    n = {name: (x[:, ACTUAL.index(name)] / nom[name] - 1.0) / UNC_COEFF[name] for name in ROOT_NAMES}
    np.testing.assert_allclose(n["actual_frame_pole_re"], n["actual_frame_pole_im"], rtol=0, atol=FRAME_NORMAL_ABS,
                               err_msg="one normal scales the frame pole (real and imaginary part alike)")
    independent = [name for name in ROOT_NAMES if name != "actual_frame_pole_im"]
    r = np.corrcoef(np.array([n[name] for name in independent]))
    off = np.abs(r - np.eye(len(independent)))
    i, j = np.unravel_index(np.argmax(off), off.shape)
    assert off.max() < UNC_CORR_MAX, f"correlation {r[i, j]:.3f} between {independent[i]} and {independent[j]}"


def test_uncertain_plant_keeps_nominal_dc_gains(uncertain_samples):
    x = uncertain_samples["samples"]
    dc_nom = CONST["plant_nominal_zpk"]["dc_gain"]
    worst = 0.0
    for row in x:
        zpk = zpk_from_actual(actual_dict(row))
        for name in ENTRIES:
            i, j = ENTRY_IO[name]
            worst = max(worst, abs(dc_gain(*zpk[name]) / dc_nom[i][j] - 1.0))
    assert worst < PLANT_DC_RTOL, f"largest relative DC-gain change {worst:.3e}"
    # while the gains themselves do move
    assert np.std(x[:, ACTUAL.index("actual_h11_gain")]) > 0.05 * CONST["plant_nominal_zpk"]["H11"]["gain"]


def test_uncertain_plant_same_seed_same_plant(uncertain_samples, fmus):
    x = uncertain_samples["samples"]
    again = uncertain_samples["again"]
    for row, seed in zip(again, [0, 1, 57, 199]):
        assert row.tobytes() == x[seed].tobytes(), f"seed {seed}: a second instantiation gives another plant"
    assert len({row.tobytes() for row in x}) == N_SEEDS, "different seeds must give different plants"
    # simulate_fmu (its own extraction, one step) reads the same sample
    res = simulate(fmus, "plant", DT, ACTUAL, start_values={"uncertain": True, "plant_seed": 57, "noise": False})
    np.testing.assert_array_equal(np.array([res[name][0] for name in ACTUAL]), x[57])


NOISE_STD = float(np.sqrt(CONST["sensor_noise"]["Cov_bandlimited"] / CONST["sensor_noise"]["Ts"]))  # 0.0123935


def noise_run(fmus, seed, stop, h=DT):
    res = simulate(fmus, "plant", stop, ("x_meas_1", "x_meas_2"), h=h, start_values={"noise_seed": seed})
    return np.column_stack([res["x_meas_1"], res["x_meas_2"]])


def test_noise_standard_deviation_and_whiteness(fmus):
    assert NOISE_STD == pytest.approx(0.0123935, rel=1e-5)
    y = noise_run(fmus, 123, 16.0)  # zero command, plant at rest: x_meas is the noise alone
    n = y.shape[0]
    std = float(np.std(y, ddof=1))
    assert abs(std / NOISE_STD - 1.0) < NOISE_STD_REL, f"noise std {std:.6g} vs {NOISE_STD:.6g}"
    z = y / NOISE_STD
    lim = NOISE_MOMENT_SIGMAS / np.sqrt(n)
    assert np.all(np.abs(z.mean(axis=0)) < lim), z.mean(axis=0)
    assert abs(np.mean(z[:, 0] * z[:, 1])) < lim, "the two sensors' noises are independent"
    for i in range(2):
        assert abs(np.mean(z[1:, i] * z[:-1, i])) < lim, "white: no lag-1 correlation"


def test_noise_seed_reproducible_bit_for_bit_and_independent_of_reads(fmus, open_slave):
    a = noise_run(fmus, 42, 1.0)
    b = noise_run(fmus, 42, 1.0)
    assert a.tobytes() == b.tobytes(), "same noise_seed, same noise sequence"
    c = noise_run(fmus, 43, 1.0)
    assert not np.any(a == c), "another noise_seed gives another sequence"
    assert abs(np.corrcoef(a[:, 0], c[:, 0])[0, 1]) < NOISE_MOMENT_SIGMAS / np.sqrt(a.shape[0])
    # reading the outputs three times per step (and other outputs in between) changes nothing
    s = open_slave("plant", "reads")
    s.initialize(noise_seed=42)
    rows = s.run(a.shape[0], ("x_meas_1", "x_meas_2", "x_est", "f_x", "x_meas_1"), reads=3)
    assert rows[:, :2].tobytes() == a.tobytes()


def test_noise_held_within_a_noise_sample_at_4096_hz(fmus):
    fine = noise_run(fmus, 7, 0.5, h=1.0 / 4096.0)
    coarse = noise_run(fmus, 7, 0.5)
    groups = fine[: (fine.shape[0] // 4) * 4].reshape(-1, 4, 2)
    assert np.all(groups == groups[:, :1, :]), "noise held over the 4 steps of one noise sample"
    assert np.all(groups[1:, 0, :] != groups[:-1, 0, :]), "a new noise sample every noise_sample_time"
    # the noise is a function of the sample index: the same values as at 1/1024 s
    assert fine[::4].tobytes() == coarse[: fine[::4].shape[0]].tobytes()


# =========================================================================== 4. two instances in one process
def test_two_structure_instances_are_independent(open_slave):
    n = 1024
    t = np.arange(n) * DT
    ag_ref = pulse_ag(n)
    ag_ns = 0.8 * np.sin(2 * np.pi * 2.5 * t)
    f = force_inputs(n)
    inp_ref = lambda k: {"ag": ag_ref[k]}  # noqa: E731
    inp_ns = lambda k: {"ag": ag_ns[k], **{key: v[k] for key, v in f.items()}}  # noqa: E731

    solo = {}
    for name, ref_model, inp in (("ref", True, inp_ref), ("ns", False, inp_ns)):
        s = open_slave("structure", name)
        s.initialize(reference_model=ref_model, ground_motion="")
        solo[name] = s.run(n, STRUCTURE_OUTPUTS, inputs=inp)
    ref = open_slave("structure", "ref")
    ns = open_slave("structure", "ns")
    ref.initialize(reference_model=True, ground_motion="")
    ns.initialize(reference_model=False, ground_motion="")
    both = {"ref": [], "ns": []}
    for k in range(n):
        ref.set(**inp_ref(k))
        ns.set(**inp_ns(k))
        both["ns"].append(ns.get(STRUCTURE_OUTPUTS))
        both["ref"].append(ref.get(STRUCTURE_OUTPUTS))
        ref.step()
        ns.step()
    for name in ("ref", "ns"):
        assert np.array(both[name]).tobytes() == solo[name].tobytes(), f"'{name}' interleaved != solo"
    assert not np.array_equal(solo["ref"], solo["ns"])
    # and the solo reference run is the oracle's
    fr = osr.reference_frame(CONST)
    exp = osr.outputs(osr.newmark(fr, osr.loads(fr, ag_ref)))
    compare_structure({nm: solo["ref"][:, i] for i, nm in enumerate(STRUCTURE_OUTPUTS)}, exp, "ref solo")


def test_two_plant_instances_are_independent(open_slave):
    n = 512
    u = lambda k: {"u_1": np.sin(0.02 * k), "u_2": 0.3 * np.cos(0.05 * k)}  # noqa: E731
    params = {"a": dict(uncertain=True, plant_seed=3, noise_seed=5, estimator=1),
              "b": dict(uncertain=True, plant_seed=4, noise_seed=6, estimator=0)}
    solo = {}
    for name, p in params.items():
        s = open_slave("plant", name)
        s.initialize(**p)
        solo[name] = s.run(n, PLANT_OUTPUTS, inputs=u)
    a, b = open_slave("plant", "a"), open_slave("plant", "b")
    a.initialize(**params["a"])
    b.initialize(**params["b"])
    rows = {"a": [], "b": []}
    for k in range(n):
        for name, s in (("b", b), ("a", a)):
            s.set(**u(k))
            rows[name].append(s.get(PLANT_OUTPUTS))
        a.step()
        b.step()
    for name in params:
        assert np.array(rows[name]).tobytes() == solo[name].tobytes(), f"plant '{name}' interleaved != solo"


# =========================================================================== 5. calls in the wrong state
def expect_error(log: LogCapture, call, *args, mentions=()):
    """The call raises FMICallException with status fmi2Error, and an error message naming it was logged."""
    n = len(log.messages)
    with pytest.raises(FMICallException) as info:
        call(*args)
    assert info.value.status == fmi2Error, f"status {info.value.status}, expected fmi2Error (3)"
    errors = log.errors_since(n)
    assert errors, f"{info.value.function}: no fmi2Error message was logged"
    text = " | ".join(m.message for m in errors)
    for m in errors:
        assert m.category == "logStatusError", m
    for needle in (info.value.function, *mentions):
        assert needle in text, f"the log message {text!r} does not mention {needle!r}"
    return text


DEFAULT_INPUTS = {
    "controller": {"x_target_1": 0.5, "x_target_2": -0.25},
    "plant": {"u_1": 1.0},
    "structure": {"ag": 1.0},
}
FIXED_PARAMETER = {"controller": ("gamma_factor", 1.2), "plant": ("noise_std", 0.02),
                   "structure": ("ground_motion_scale", 0.5)}
START_PARAMS = {"controller": {"mode": 0}, "plant": {"noise": False}, "structure": {"reference_model": True}}


def check_valid_sequence_after_reset(kind: str, s: Slave):
    """fmi2Reset, then a normal initialisation and a few steps give sane, finite outputs."""
    s.fmu.reset()
    s.initialize(**START_PARAMS[kind])
    outputs = {"controller": ("u_1", "u_2"), "plant": ("x_meas_1", "x_meas_2"), "structure": ("x", "theta")}[kind]
    rows = s.run(4, outputs, inputs=lambda k: DEFAULT_INPUTS[kind])
    assert np.all(np.isfinite(rows))
    if kind == "controller":
        np.testing.assert_array_equal(rows, [[0.5, -0.25]] * 4)  # mode 0
    elif kind == "plant":
        assert rows[0, 0] == 0.0 and rows[-1, 0] > 0.0  # rest, then the step response starts
    else:
        assert rows[0, 0] < 0.0  # ground acceleration to +x pushes the frame to -x relative to the ground


def logging_slave(open_slave, kind: str, name: str, initialize: bool = True):
    """(log, slave): an instance `<name>-<kind>` of `kind` that logs into a LogCapture of its own, initialised
    with START_PARAMS[kind] unless `initialize` is false."""
    log = LogCapture()
    s = open_slave(kind, f"{name}-{kind}", log=log)
    if initialize:
        s.initialize(**START_PARAMS[kind])
    return log, s


@pytest.mark.parametrize("kind", KINDS)
def test_do_step_and_get_before_initialisation_are_errors(kind, open_slave):
    log, s = logging_slave(open_slave, kind, "early", initialize=False)
    expect_error(log, s.fmu.doStep, 0.0, DT, mentions=("Instantiated",))
    expect_error(log, s.fmu.getReal, [s.vr(next(iter(DEFAULT_INPUTS[kind])))], mentions=("Instantiated",))
    assert all(m.instance == f"early-{kind}" for m in log.messages)
    check_valid_sequence_after_reset(kind, s)


@pytest.mark.parametrize("kind", KINDS)
def test_set_fixed_parameter_after_initialisation_is_an_error(kind, open_slave):
    log, s = logging_slave(open_slave, kind, "fixed")
    name, value = FIXED_PARAMETER[kind]
    assert s.vars[name].variability == "fixed" and s.vars[name].causality == "parameter"
    before = s.get([name])
    expect_error(log, s.fmu.setReal, [s.vr(name)], [value], mentions=(name,))
    assert s.get([name]) == before, "a rejected set must not change the value"
    check_valid_sequence_after_reset(kind, s)


@pytest.mark.parametrize("kind", KINDS)
def test_unknown_value_reference_is_an_error(kind, open_slave):
    log, s = logging_slave(open_slave, kind, "vr")
    bad = 9999
    assert bad not in {v.valueReference for v in s.md.modelVariables}
    expect_error(log, s.fmu.getReal, [bad], mentions=(str(bad),))
    expect_error(log, s.fmu.setReal, [bad], [1.0], mentions=(str(bad),))
    check_valid_sequence_after_reset(kind, s)


@pytest.mark.parametrize("kind", KINDS)
def test_wrong_communication_point_is_an_error(kind, open_slave):
    log, s = logging_slave(open_slave, kind, "time")
    s.step()
    expect_error(log, s.fmu.doStep, 0.5, DT, mentions=("currentCommunicationPoint",))
    # a communication point a few ulps off (a master that accumulates t += h) is accepted
    t_off = np.nextafter(np.nextafter(s.time, 1.0), 1.0)
    assert t_off != s.time
    s.fmu.doStep(currentCommunicationPoint=float(t_off), communicationStepSize=DT)
    check_valid_sequence_after_reset(kind, s)


@pytest.mark.parametrize("kind,parameter", [("controller", "sample_time"), ("structure", "integration_step")])
def test_wrong_step_size_is_an_error(kind, parameter, open_slave, mds):
    """A step that is not a whole number of samples is rejected at the first doStep, naming the parameter, and
    the model description says so (canHandleVariableCommunicationStepSize="false")."""
    assert mds[kind].coSimulation.canHandleVariableCommunicationStepSize is False
    log, s = logging_slave(open_slave, kind, "h")
    expect_error(log, s.fmu.doStep, 0.0, 1.5 * DT, mentions=(parameter, "whole number"))
    check_valid_sequence_after_reset(kind, s)


# Inputs that change at every point, for the step-size tests (a plant command, targets and measurements, forces).
STEP_INPUTS = {
    "controller": lambda k: {"x_target_1": 5.0 * np.sin(0.05 * k), "x_target_2": -3.0 * np.sin(0.03 * k),
                             "x_meas_1": 4.0 * np.sin(0.05 * k - 0.2), "x_meas_2": -2.5 * np.sin(0.03 * k - 0.2)},
    "plant": lambda k: {"u_1": 2.0 * np.sin(0.05 * k), "u_2": -np.sin(0.03 * k)},
    "structure": lambda k: {"f_x": 2e4 * np.sin(0.05 * k), "m_j7": 1e3 * np.sin(0.04 * k),
                            "m_j6": -1e3 * np.sin(0.02 * k)},
}
STEP_PARAMS = {"controller": {"mode": 2}, "plant": {"noise": True}, "structure": {"ground_motion": "el-centro"}}
STEP_OUTPUTS = {"controller": CONTROLLER_OUTPUTS, "plant": PLANT_OUTPUTS, "structure": STRUCTURE_OUTPUTS}


def run_with_clock(s: Slave, kind: str, points: int, h: float, every: int = 1) -> np.ndarray:
    """Outputs at `points` communication points t_n = n h (a host clock of step h, as libcosim's integer
    nanoseconds give), with the inputs of sample k = n * every set before each read."""
    s.initialize(**STEP_PARAMS[kind])
    rows = []
    for n in range(points):
        s.set(**STEP_INPUTS[kind](n * every))
        rows.append(s.get(STEP_OUTPUTS[kind]))
        s.fmu.doStep(currentCommunicationPoint=n * h, communicationStepSize=h)
    return np.array(rows)


@pytest.mark.parametrize("kind", KINDS)
def test_nanosecond_steps_equal_exact_steps(kind, open_slave):
    """An integer-nanosecond clock (libcosim) sends 1/1024 s as 976562e-9 s and its points drift by half a
    nanosecond a step: every FMU takes such a step as exactly one sample, so 3000 points (2.9 s, the noise
    and the record included) give the same outputs, bit for bit, as exact steps of 1/1024 s."""
    exact = run_with_clock(open_slave(kind, "exact"), kind, 3000, DT)
    ns = run_with_clock(open_slave(kind, "ns"), kind, 3000, 976562e-9)
    assert np.all(np.isfinite(exact))
    np.testing.assert_array_equal(ns, exact)


@pytest.mark.parametrize("kind", ["controller", "structure"])
def test_a_multiple_of_the_sample_time_runs_that_many_samples(kind, open_slave):
    """A step of 4 samples runs 4 samples with the inputs held: the same as 4 steps of one sample with the same
    inputs, at every fourth point, bit for bit."""
    coarse = run_with_clock(open_slave(kind, "coarse"), kind, 500, 4 * DT, every=4)
    fine = open_slave(kind, "fine")
    fine.initialize(**STEP_PARAMS[kind])
    rows = []
    for n in range(2000):
        if n % 4 == 0:
            fine.set(**STEP_INPUTS[kind](n))
            rows.append(fine.get(STEP_OUTPUTS[kind]))
        fine.fmu.doStep(currentCommunicationPoint=n * DT, communicationStepSize=DT)
    np.testing.assert_array_equal(coarse, np.array(rows))


def test_controller_outputs_read_before_the_inputs_use_the_held_targets(open_slave):
    """A Jacobi master reads u at t_k before it sets that point's targets. The controller then answers with the
    reference held from t_k-1 (no extrapolation from a history that holds the last target twice), and the
    extrapolation history advances once per sample, in doStep: a run that reads before every set commits
    exactly the states of a run that never reads early (the u read after the set agree bit for bit)."""
    early, plain = open_slave("controller", "early"), open_slave("controller", "plain")
    for s in (early, plain):
        s.initialize(mode=2)
    held_u, u_early, u_plain = [], [], []
    for k in range(400):
        if k > 0:
            held_u.append(early.get(("u_1", "u_2")))  # inputs of k-1 still held
        for s, out in ((early, u_early), (plain, u_plain)):
            s.set(**STEP_INPUTS["controller"](k))
            out.append(s.get(("u_1", "u_2")))
            s.fmu.doStep(currentCommunicationPoint=k * DT, communicationStepSize=DT)
    np.testing.assert_array_equal(np.array(u_early), np.array(u_plain))
    # The early reads differ from the reads after the set (they use the held reference and measurements) ...
    assert not np.array_equal(np.array(held_u), np.array(u_plain[1:]))
    assert np.all(np.isfinite(held_u))


def test_early_reads_hold_the_extrapolated_reference(open_slave):
    """The reference the loop tracks (local x_ref_1), on a ramp target x_target_1 = 0.1 k mm, which the default
    extrapolation (a quadratic fitted to the last 12 samples) predicts exactly: read after the set at sample k it
    is x_target_1(k + eta_1); read before the set (Jacobi) it is the reference of sample k-1, bit for bit, not an extrapolation from a history that holds
    x_target_1(k-1) twice."""
    s = open_slave("controller", "ramp")
    # Without the start-up fade (docs/realizability.md), which scales the reference of the first
    # 0.25 s sample by sample: this test is about which target samples the extrapolation uses.
    s.initialize(mode=2, startup_time=0.0)
    eta = s.get(("eta_1",))[0]
    slope = 0.1
    previous = None
    for k in range(40):
        if k > 0:
            early = s.get(("x_ref_1",))[0]
            assert early == previous, f"sample {k}: early read {early}, reference of sample {k - 1} {previous}"
        s.set(x_target_1=slope * k, x_target_2=0.0, x_meas_1=0.0, x_meas_2=0.0)
        previous = s.get(("x_ref_1",))[0]
        if k >= 11:  # the default pe_window's 12 samples are all on the ramp: its extrapolation is exact
            assert previous == pytest.approx(slope * (k + eta), abs=1e-9)
        s.fmu.doStep(currentCommunicationPoint=k * DT, communicationStepSize=DT)


def test_structure_without_excitation_says_so(open_slave):
    """The structure alone with its defaults (no ground motion, ag never set) says at initialisation, in its log,
    that its frame will stay at rest; with a record, or with ag set, it says nothing."""
    said = {}
    for case, params in (("defaults", {}), ("record", {"ground_motion": "kobe"}), ("ag", {"ag": 0.5})):
        log = LogCapture()
        s = open_slave("structure", f"quiet-{case}", log=log, logging_on=True)
        s.initialize(**params)
        said[case] = [m.message for m in log.messages if "no ground motion" in m.message]
    assert any("ag is 0" in m for m in said["defaults"]), said
    assert not said["record"] and not said["ag"], said


def test_plant_accepts_variable_step_sizes(open_slave):
    """The plant re-discretises for each new step size (canHandleVariableCommunicationStepSize)."""
    s = open_slave("plant", "variable-h")
    s.initialize(noise=False)
    t = 0.0
    for h in (DT, DT / 4, DT / 4, DT / 2, DT):
        s.set(u_1=1.0)
        s.fmu.doStep(t, h)
        t += h
    # u_1 = 1 held from t = 0: x_meas at t = 3 dt is the step response at 3 dt, however the steps were cut
    y = s.get(("x_meas_1",))[0]
    _, ys = scipy.signal.step(scipy.signal.ZerosPolesGain(*nominal_zpk()["H11"]), T=[0.0, 3 * DT])
    assert y == pytest.approx(ys[-1], rel=VARIABLE_STEP_RTOL)


# =========================================================================== 6. FMU state
STATE_CASES = {
    "plant": dict(params=dict(uncertain=True, plant_seed=5, noise=True, noise_seed=77, estimator=1),
                  outputs=PLANT_OUTPUTS,
                  inputs=lambda k: {"u_1": 2.0 * np.sin(0.013 * k), "u_2": np.sin(0.031 * k) - 0.2}),
    "controller": dict(params=dict(mode=2),
                       outputs=CONTROLLER_OUTPUTS,
                       inputs=lambda k: {"x_target_1": 5.0 * np.sin(0.012 * k), "x_target_2": 3.0 * np.sin(0.02 * k),
                                         "x_meas_1": 4.5 * np.sin(0.012 * (k - 5)),
                                         "x_meas_2": 2.9 * np.sin(0.02 * (k - 6))}),
    "structure": dict(params=dict(reference_model=False, ground_motion="kobe"),
                      outputs=STRUCTURE_OUTPUTS,
                      inputs=lambda k: {"f_x": 1e4 * np.sin(0.02 * k), "m_j7": 100.0, "m_j6": -50.0}),
}
STATE_SPLIT = (300, 200)  # steps before the snapshot, steps compared after it


@pytest.mark.parametrize("kind", ["plant", "controller", "structure"])
def test_get_set_fmu_state_continues_bit_for_bit(kind, open_slave):
    case = STATE_CASES[kind]
    s = open_slave(kind, f"state-{kind}")
    start = 5.0 if kind == "structure" else 0.0  # the records start with 5 s of zeros
    s.initialize(start_time=start, **case["params"])
    s.run(STATE_SPLIT[0], case["outputs"], inputs=case["inputs"])
    state = s.fmu.getFMUstate()
    n_at = s.n
    first = s.run(STATE_SPLIT[1], case["outputs"], inputs=case["inputs"])
    assert np.ptp(first, axis=0).max() > 0, "the continuation must not be trivial"
    s.fmu.setFMUstate(state)
    s.n = n_at
    second = s.run(STATE_SPLIT[1], case["outputs"], inputs=case["inputs"])
    assert second.tobytes() == first.tobytes(), f"{kind}: continuation after fmi2SetFMUstate differs"
    s.fmu.freeFMUstate(state)


@pytest.mark.parametrize("kind", ["plant", "controller", "structure"])
def test_serialized_fmu_state_continues_bit_for_bit_in_a_fresh_instance(kind, open_slave):
    case = STATE_CASES[kind]
    start = 5.0 if kind == "structure" else 0.0
    a = open_slave(kind, f"ser-a-{kind}")
    a.initialize(start_time=start, **case["params"])
    a.run(STATE_SPLIT[0], case["outputs"], inputs=case["inputs"])
    state = a.fmu.getFMUstate()
    blob = a.fmu.serializeFMUstate(state)
    a.fmu.freeFMUstate(state)
    assert isinstance(blob, bytes) and len(blob) > 0
    first = a.run(STATE_SPLIT[1], case["outputs"], inputs=case["inputs"])
    # a fresh instance (instantiated only, default parameters) takes the whole state from the bytes
    b = open_slave(kind, f"ser-b-{kind}")
    restored = b.fmu.deSerializeFMUstate(blob)
    b.fmu.setFMUstate(restored)
    b.fmu.freeFMUstate(restored)
    b.t0, b.n, b.h = start, STATE_SPLIT[0], DT
    second = b.run(STATE_SPLIT[1], case["outputs"], inputs=case["inputs"])
    assert second.tobytes() == first.tobytes(), f"{kind}: continuation from the serialized state differs"


# =========================================================================== initialization mode
INIT_MODE_CASES = {
    # kind: (parameters / inputs set before exit, variables read in Initialization Mode and after it)
    "plant": (dict(uncertain=True, plant_seed=9), ("actual_h11_gain", "actual_h1_zero_1", "actual_frame_pole_im")),
    "controller": (dict(mode=2), ("gamma_min", "gamma", "tau_1", "eta_1")),
    "structure": (dict(reference_model=True, ground_motion="", ag=1.0), ("x", "theta", "ag_applied")),
}


# FMI 2.0 lists calculated parameters and outputs as the unknowns of Initialization Mode: a master
# may read them there and must get the values it would read after exiting it.
@pytest.mark.parametrize("kind", ["plant", "controller", "structure"])
def test_initial_unknowns_are_computed_in_initialization_mode(kind, open_slave):
    params, names = INIT_MODE_CASES[kind]
    s = open_slave(kind, f"init-{kind}")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.set(**params)
    during = s.get(names)
    s.fmu.exitInitializationMode()
    after = s.get(names)
    assert np.all(after != 0.0)
    np.testing.assert_array_equal(during, after, err_msg=f"{kind}: {names} in Initialization Mode vs after it")


@pytest.mark.parametrize("kind", KINDS)
def test_one_get_real_of_every_variable_equals_the_calls_one_by_one(open_slave, kind):
    """Models evaluate their outputs once per fmi2GetReal (Model::get_reals): the batch, in any order
    and mixing parameters, inputs, outputs and calculated parameters, must return exactly what one
    call per variable returns, at every point of a run with changing inputs."""
    s = open_slave(kind, f"batch-{kind}")
    params = {"structure": {"reference_model": False, "ground_motion": "el-centro"}, "plant": {"noise": True}, "controller": {}}[kind]
    s.initialize(**params)
    reals = [v for v in s.md.modelVariables if v.type == "Real"]
    vrs = [v.valueReference for v in reals]
    inputs = [v.name for v in reals if v.causality == "input"]
    rng = np.random.default_rng(7)
    shuffled = list(rng.permutation(vrs))
    for k in range(40):
        s.set(**{name: 0.5 * np.sin(0.1 * k + i) for i, name in enumerate(inputs)})
        batch = s.fmu.getReal(shuffled)
        single = [s.fmu.getReal([vr])[0] for vr in shuffled]
        assert np.array_equal(np.array(batch), np.array(single)), f"{kind} at step {k}"
        assert s.fmu.getReal(shuffled) == batch, "a repeated read changed the values"
        s.step()
    outs = [v.valueReference for v in reals if v.causality == "output"]
    assert len(outs) >= 4 and any(x != 0.0 for x in s.fmu.getReal(outs)), "the run must move the outputs"
