"""`marths identify` (crates/ident, src/ops/identify.rs; docs/identification.md): from a rig's test data to its
rig file.

* The benchmark's laboratory: the excitation of `marths identify excite` played through dist/marths_plant.fmu
  (fmpy, nominal plant, sensor noise on), the recording fitted by `marths identify fit`; every entry of the
  identified rig within 1 dB and 5 degrees of data/rigs/marths.toml over 1-30 Hz, its static gains within 2 %;
  the RCHP designs of both rig files (`marths design --plant`) with gamma_min within 2 % and closed-loop delays
  within 0.1 ms.
* An uncertain plant (the FMU's `uncertain` option, one seed): the FMU reports the plant it simulates
  (`actual_*` calculated parameters); the identified model is closer to it than the nominal one, in the
  relative RMS error of the frequency-response matrix over 1-30 Hz (defined in `_rel_rms`).
* The estimate (S_uu, S_yu, H1, coherence, multiple coherence; `frf.json`) against scipy.signal `csd` and
  `coherence` on the same recording, to 1e-9 relative.
* Generality: the `single` and `three` example rigs, simulated here with scipy (ZOH discretisation of each
  entry, `dlsim`, white measurement noise), identified and compared with the rig's own model (the same 1 dB /
  5 degree / 2 % criteria), and their RCHP designs (the default weighting rule) compared as above.
* Bad input: each case exits non-zero, names the problem, and writes neither the rig file nor the report.

Tolerances: the 1 dB / 5 degree / 2 % / 0.1 ms numbers are the acceptance criteria of the identification (what
a design from the identified rig needs); the measured errors are far below them (docs/identification.md
"Tolerances measured"). 1e-9 for scipy: both compute the same sums in double precision (measured ~1e-13)."""
from __future__ import annotations

import json
import subprocess
import tomllib
from pathlib import Path

import fmpy
import numpy as np
import pytest
import scipy.signal as sig
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

DT = 1.0 / 1024.0
BAND = "0.5:200"
ORDERS_MARTHS = "2/4,1/4,2/4,1/4"
F_CHECK = np.logspace(0.0, np.log10(30.0), 300)  # 1-30 Hz
TOL_DB, TOL_DEG, TOL_DC = 1.0, 5.0, 0.02
ACTUAL = ("actual_h11_gain", "actual_h21_gain", "actual_h12_gain", "actual_h22_gain",
          "actual_h1_zero_1", "actual_h1_zero_2", "actual_h1_pole_1", "actual_h1_pole_2",
          "actual_h12_zero", "actual_h22_zero", "actual_h2_pole_1", "actual_h2_pole_2",
          "actual_frame_pole_re", "actual_frame_pole_im")
UNCERTAIN_SEED = 17


# --------------------------------------------------------------------------- helpers
def run(cmd, cwd=None):
    return subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=600)


def ok(cmd, cwd=None):
    proc = run(cmd, cwd)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    return proc


def read_csv(path: Path) -> dict:
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}


def write_csv(path: Path, columns: dict):
    names = list(columns)
    np.savetxt(path, np.column_stack([columns[n] for n in names]), delimiter=",", header=",".join(names),
               comments="", fmt="%.17g")


def excite(marths_bin, out: Path, n: int, band=BAND, amplitude=10.0, duration=128.0, seed=1) -> dict:
    ok([marths_bin, "identify", "excite", "--actuators", n, "--band", band, "--amplitude", amplitude,
        "--duration", duration, "--seed", seed, "--out", out])
    return read_csv(out)


def play_plant(fmu: Path, unzipdir: Path, u: np.ndarray, **params) -> tuple[np.ndarray, dict]:
    """Drives the plant FMU as the benchmark's master does: at t_k set u_k, read x_meas(t_k), doStep.
    Returns x_meas (samples x 2) and the `actual_*` parameters (the simulated plant)."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="ident")
    s.instantiate()
    try:
        s.setupExperiment(startTime=0.0)
        for name, value in params.items():
            if isinstance(value, bool):
                s.setBoolean([vr[name]], [value])
            else:
                s.setInteger([vr[name]], [int(value)])
        s.enterInitializationMode()
        s.exitInitializationMode()
        actual = dict(zip(ACTUAL, s.getReal([vr[a] for a in ACTUAL])))
        vu, vy = [vr["u_1"], vr["u_2"]], [vr["x_meas_1"], vr["x_meas_2"]]
        y = np.zeros_like(u)
        for k in range(u.shape[0]):
            s.setReal(vu, [float(u[k, 0]), float(u[k, 1])])
            y[k] = s.getReal(vy)
            s.doStep(currentCommunicationPoint=k * DT, communicationStepSize=DT)
        s.terminate()
    finally:
        s.freeInstance()
    return y, actual


def _roots(values, scale=1.0):
    out = []
    for r in values:
        if isinstance(r, list):
            out += [complex(r[0], abs(r[1])) * scale, complex(r[0], -abs(r[1])) * scale]
        else:
            out.append(complex(r * scale, 0.0))
    return np.array(out, dtype=complex)


def rig_zpk(path: Path) -> dict:
    """{(i, j): (zeros, poles, gain)} (rad/s, 1-based indices) of a transfer-matrix rig file."""
    rig = tomllib.loads(Path(path).read_text())
    scale = 2 * np.pi if rig["plant"].get("frequency_unit") == "Hz" else 1.0
    out = {}
    for e in rig["plant"]["entry"]:
        z, p = _roots(e.get("zeros", []), scale), _roots(e.get("poles", []), scale)
        k = e["gain"] if "gain" in e else e["dc_gain"] * np.prod(-p).real / np.prod(-z).real
        out[(e["output"], e["input"])] = (z, p, float(k))
    return out


def zpk_eval(zpk, s):
    z, p, k = zpk
    s = np.asarray(s, dtype=complex)
    return k * np.prod([s - x for x in z], axis=0) / np.prod([s - x for x in p], axis=0)


def actual_zpk(a: dict) -> dict:
    frame = [complex(a["actual_frame_pole_re"], a["actual_frame_pole_im"]),
             complex(a["actual_frame_pole_re"], -a["actual_frame_pole_im"])]
    h1_z = np.array([a["actual_h1_zero_1"], a["actual_h1_zero_2"]], dtype=complex)
    h1_p = np.array([a["actual_h1_pole_1"], a["actual_h1_pole_2"], *frame])
    h2_p = np.array([a["actual_h2_pole_1"], a["actual_h2_pole_2"], *frame])
    return {(1, 1): (h1_z, h1_p, a["actual_h11_gain"]), (2, 1): (h1_z, h1_p, a["actual_h21_gain"]),
            (1, 2): (np.array([a["actual_h12_zero"]], dtype=complex), h2_p, a["actual_h12_gain"]),
            (2, 2): (np.array([a["actual_h22_zero"]], dtype=complex), h2_p, a["actual_h22_gain"])}


def entry_errors(model: dict, truth: dict) -> dict:
    """Per entry: max |dB| and |degree| error over 1-30 Hz, and the relative static-gain error."""
    s = 2j * np.pi * F_CHECK
    out = {}
    for key, zt in truth.items():
        r = zpk_eval(model[key], s) / zpk_eval(zt, s)
        dc = zpk_eval(model[key], 0.0) / zpk_eval(zt, 0.0)
        out[key] = (float(np.max(np.abs(20 * np.log10(np.abs(r))))), float(np.max(np.abs(np.angle(r, deg=True)))),
                    float(abs(dc.real - 1.0)))
    return out


def _rel_rms(model: dict, truth: dict) -> float:
    """sqrt(sum_k ||G_model(j w_k) - G(j w_k)||_F^2 / sum_k ||G(j w_k)||_F^2) over the 1-30 Hz grid."""
    s = 2j * np.pi * F_CHECK
    num = sum(np.sum(np.abs(zpk_eval(model[k], s) - zpk_eval(zt, s)) ** 2) for k, zt in truth.items())
    den = sum(np.sum(np.abs(zpk_eval(zt, s)) ** 2) for zt in truth.values())
    return float(np.sqrt(num / den))


def fit_cmd(marths_bin, csv, n, out, report, orders, extra=(), outputs=None):
    inputs = ",".join(f"u_{i + 1}" for i in range(n))
    outputs = outputs or ",".join(f"x_meas_{i + 1}" for i in range(n))
    return [marths_bin, "identify", "fit", csv, "--inputs", inputs, "--outputs", outputs, "--order", orders,
            "--band", BAND, "--out", out, "--report", report, *extra]


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def plant_fmu(dist, tmp_path_factory):
    fmu = dist / "marths_plant.fmu"
    return fmu, Path(fmpy.extract(str(fmu), unzipdir=str(tmp_path_factory.mktemp("plant"))))


@pytest.fixture(scope="module")
def nominal(marths_bin, plant_fmu, repo_root, tmp_path_factory):
    """The excitation played through the nominal plant with sensor noise, fitted with marths.toml's design."""
    d = tmp_path_factory.mktemp("ident_nominal")
    ex = excite(marths_bin, d / "excite.csv", 2)
    u = np.column_stack([ex["u_1"], ex["u_2"]])
    y, _ = play_plant(*plant_fmu, u, noise=True, uncertain=False)
    write_csv(d / "test.csv", {"time": ex["time"], "u_1": u[:, 0], "u_2": u[:, 1],
                               "x_meas_1": y[:, 0], "x_meas_2": y[:, 1]})
    proc = ok(fit_cmd(marths_bin, d / "test.csv", 2, d / "rig.toml", d / "report", ORDERS_MARTHS,
                      ["--design-from", repo_root / "data/rigs/marths.toml"]))
    return {"dir": d, "rig": d / "rig.toml", "report": d / "report", "stdout": proc.stdout}


# --------------------------------------------------------------------------- the benchmark's laboratory
def test_excitation_is_deterministic_and_orthogonal(marths_bin, tmp_path):
    a = excite(marths_bin, tmp_path / "a.csv", 3, band="1:50", amplitude=2.0, duration=16.0, seed=5)
    b = excite(marths_bin, tmp_path / "b.csv", 3, band="1:50", amplitude=2.0, duration=16.0, seed=5)
    c = excite(marths_bin, tmp_path / "c.csv", 3, band="1:50", amplitude=2.0, duration=16.0, seed=6)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes(), "same seed, same bits"
    assert not np.array_equal(a["u_1"], c["u_1"])
    assert np.allclose(a["time"], np.arange(a["time"].size) * DT, rtol=0, atol=1e-12)
    for i in range(3):
        assert abs(np.max(np.abs(a[f"u_{i + 1}"])) - 2.0) < 1e-12
    # The orthogonal design: over one block (4 periods of 2048 samples) the inputs' line spectra are orthogonal.
    block = 4 * 2048
    spec = np.array([np.fft.rfft(a[f"u_{i + 1}"][:block]) for i in range(3)])
    lines = np.abs(spec[0]) > 1e-6 * np.max(np.abs(spec[0]))
    m = spec[:, lines] / np.linalg.norm(spec[:, lines], axis=0, keepdims=True)
    gram = np.abs(np.einsum("ik,jk->ijk", m, m.conj()))
    off = max(gram[i, j].max() for i in range(3) for j in range(3) if i != j)
    assert off < 1e-9, off


def test_nominal_plant_entries_within_1db_5deg_and_dc_2pct(nominal, repo_root):
    model = rig_zpk(nominal["rig"])
    truth = rig_zpk(repo_root / "data/rigs/marths.toml")
    errs = entry_errors(model, truth)
    print("\n(entry): max dB, max deg over 1-30 Hz, DC relative error")
    for key, (db, deg, dc) in sorted(errs.items()):
        print(f"  H{key[0]}{key[1]}: {db:.4f} dB, {deg:.4f} deg, {100 * dc:.4f} %")
    for key, (db, deg, dc) in errs.items():
        assert db <= TOL_DB and deg <= TOL_DEG and dc <= TOL_DC, (key, db, deg, dc)
    report = (nominal["report"] / "report.md").read_text()
    assert "| H21 |" in report
    for name in ("frf_H11.png", "frf_H12.png", "frf_H21.png", "frf_H22.png", "coherence.png", "frf.json"):
        assert (nominal["report"] / name).stat().st_size > 1000, name


def test_band_and_segment_found_from_the_excitation(nominal, marths_bin, repo_root, tmp_path):
    """Without --band, the fit finds the excitation's grid (4096-sample segments) and band (0.5-200 Hz)."""
    cmd = fit_cmd(marths_bin, nominal["dir"] / "test.csv", 2, tmp_path / "rig.toml", tmp_path / "report",
                  ORDERS_MARTHS, ["--design-from", repo_root / "data/rigs/marths.toml"])
    i = cmd.index("--band")
    ok(cmd[:i] + cmd[i + 2:])
    assert (tmp_path / "rig.toml").read_text() == nominal["rig"].read_text()


def test_recording_with_a_pretrigger(nominal, marths_bin, repo_root, tmp_path):
    """A lab's recording starts before the excitation: 1000 samples of rest (not a multiple of the segment's
    half) shift the Welch segments off the design's stretches; the entries stay within the criteria."""
    rec = read_csv(nominal["dir"] / "test.csv")
    k = 1000
    cols = {c: np.concatenate([np.zeros(k), v]) for c, v in rec.items() if c != "time"}
    write_csv(tmp_path / "late.csv", {"time": np.arange(rec["time"].size + k) * DT} | cols)
    cmd = fit_cmd(marths_bin, tmp_path / "late.csv", 2, tmp_path / "rig.toml", tmp_path / "report", ORDERS_MARTHS)
    i = cmd.index("--band")
    ok(cmd[:i] + cmd[i + 2:])
    errs = entry_errors(rig_zpk(tmp_path / "rig.toml"), rig_zpk(repo_root / "data/rigs/marths.toml"))
    for key, (db, deg, dc) in errs.items():
        assert db <= TOL_DB and deg <= TOL_DEG and dc <= TOL_DC, (key, db, deg, dc)


def test_designs_from_identified_and_nominal_rig_agree(nominal, marths_bin, repo_root, tmp_path):
    ok([marths_bin, "design", "--plant", nominal["rig"], "--json", tmp_path / "id.json"])
    ok([marths_bin, "design", "--plant", repo_root / "data/rigs/marths.toml", "--json", tmp_path / "nom.json"])
    d_id = json.loads((tmp_path / "id.json").read_text())
    d_nom = json.loads((tmp_path / "nom.json").read_text())
    print(f"\ngamma_min identified {d_id['gamma_min']:.5f}, nominal {d_nom['gamma_min']:.5f}")
    print(f"delays (ms) identified {np.array(d_id['delay_s']) * 1e3}, nominal {np.array(d_nom['delay_s']) * 1e3}")
    assert abs(d_id["gamma_min"] - d_nom["gamma_min"]) <= 0.02 * d_nom["gamma_min"]
    assert np.max(np.abs(np.array(d_id["delay_s"]) - np.array(d_nom["delay_s"]))) <= 0.1e-3


def test_uncertain_plant_identified_closer_than_nominal(marths_bin, plant_fmu, repo_root, tmp_path):
    ex = excite(marths_bin, tmp_path / "excite.csv", 2, seed=2)
    u = np.column_stack([ex["u_1"], ex["u_2"]])
    y, actual = play_plant(*plant_fmu, u, noise=True, uncertain=True, plant_seed=UNCERTAIN_SEED)
    write_csv(tmp_path / "test.csv", {"time": ex["time"], "u_1": u[:, 0], "u_2": u[:, 1],
                                      "x_meas_1": y[:, 0], "x_meas_2": y[:, 1]})
    ok(fit_cmd(marths_bin, tmp_path / "test.csv", 2, tmp_path / "rig.toml", tmp_path / "report", ORDERS_MARTHS))
    truth = actual_zpk(actual)
    e_id = _rel_rms(rig_zpk(tmp_path / "rig.toml"), truth)
    e_nom = _rel_rms(rig_zpk(repo_root / "data/rigs/marths.toml"), truth)
    print(f"\nrelative RMS error over 1-30 Hz against the seed-{UNCERTAIN_SEED} plant: identified {e_id:.3e}, "
          f"nominal {e_nom:.3e}")
    assert e_nom > 0.02, "the sampled plant must differ from the nominal one"
    assert e_id < 0.2 * e_nom, (e_id, e_nom)


@pytest.mark.filterwarnings("ignore:invalid value encountered in divide")  # scipy's coherence at DC (0/0)
def test_estimate_matches_scipy(nominal):
    d = json.loads((nominal["report"] / "frf.json").read_text())
    rec = read_csv(nominal["dir"] / "test.csv")
    fs = 1.0 / d["sample_time_s"]
    kw = dict(fs=fs, window="hann", nperseg=d["nperseg"], noverlap=d["noverlap"], detrend="constant")
    bins = np.array(d["bins"])
    f, _ = sig.welch(rec["u_1"], **kw)
    assert np.allclose(f[bins], d["freq_hz"], rtol=1e-12, atol=0)
    ins, outs = d["inputs"], d["outputs"]
    cx = lambda key: np.array(d[key]["re"]) + 1j * np.array(d[key]["im"])  # noqa: E731
    suu, syu, h = cx("suu"), cx("syu"), cx("h")
    suu_ref = np.zeros_like(suu)
    syu_ref = np.zeros_like(syu)
    for j, uj in enumerate(ins):
        for k, uk in enumerate(ins):
            suu_ref[:, j, k] = sig.csd(rec[uk], rec[uj], **kw)[1][bins]  # E[U_j conj(U_k)]
        for i, yi in enumerate(outs):
            syu_ref[:, i, j] = sig.csd(rec[uj], rec[yi], **kw)[1][bins]  # E[Y_i conj(U_j)]
    h_ref = np.transpose(np.linalg.solve(np.transpose(suu_ref, (0, 2, 1)), np.transpose(syu_ref, (0, 2, 1))),
                         (0, 2, 1))
    syy_ref = np.array([sig.welch(rec[yi], **kw)[1][bins] for yi in outs]).T
    coh_ref = np.zeros((bins.size, len(outs), len(ins)))
    for i, yi in enumerate(outs):
        for j, uj in enumerate(ins):
            coh_ref[:, i, j] = sig.coherence(rec[uj], rec[yi], **kw)[1][bins]
    mult_ref = np.real(np.einsum("bij,bij->bi", h_ref, syu_ref.conj())) / syy_ref

    def worst(a, ref):  # per bin, relative to the largest magnitude of the matrix at that bin
        scale = np.max(np.abs(ref).reshape(ref.shape[0], -1), axis=1)
        return float(np.max(np.abs(a - ref).reshape(ref.shape[0], -1).max(axis=1) / scale))

    errs = {"S_uu": worst(suu, suu_ref), "S_yu": worst(syu, syu_ref), "S_yy": worst(np.array(d["syy"]), syy_ref),
            "H1": float(np.max(np.abs(h - h_ref) / np.abs(h_ref))),
            "coherence": float(np.max(np.abs(np.array(d["coherence"]) - coh_ref) / coh_ref)),
            "multiple coherence": float(np.max(np.abs(np.array(d["multiple_coherence"]) - mult_ref) / mult_ref))}
    print("\nrelative differences to scipy:", {k: f"{v:.2e}" for k, v in errs.items()})
    for k, v in errs.items():
        assert v <= 1e-9, (k, v)


# --------------------------------------------------------------------------- generality: other rigs
def simulate_rig(zpk: dict, u: np.ndarray, noise_std: float, seed: int) -> np.ndarray:
    """y_k = sum_j (ZOH discretisation of H_ij) applied to u_j, x_0 = 0, plus white noise."""
    n = u.shape[1]
    y = np.zeros_like(u)
    for (i, j), (z, p, k) in zpk.items():
        a, b, c, dd = sig.zpk2ss(z, p, k)
        ad, bd, cd, d2, _ = sig.cont2discrete((a, b, c, dd), DT, method="zoh")
        _, yo, _ = sig.dlsim((ad, bd, cd, d2, DT), u[:, j - 1])
        y[:, i - 1] += yo[:, 0]
    rng = np.random.default_rng(seed)
    return y + noise_std * rng.standard_normal((u.shape[0], n))


@pytest.mark.parametrize("name,orders", [("single", "2/4"), ("three", "0/3,1/3,1/3,1/3,0/3,1/3,1/3,1/3,0/3")])
def test_other_rigs_identified_from_scipy_simulations(name, orders, marths_bin, repo_root, tmp_path):
    rig_file = repo_root / f"data/rigs/{name}.toml"
    truth = rig_zpk(rig_file)
    n = max(i for i, _ in truth)
    ex = excite(marths_bin, tmp_path / "excite.csv", n, seed=3)
    u = np.column_stack([ex[f"u_{j + 1}"] for j in range(n)])
    y = simulate_rig(truth, u, noise_std=0.0123935, seed=4)
    cols = {"time": ex["time"]} | {f"u_{j + 1}": u[:, j] for j in range(n)} | {f"x_{i + 1}": y[:, i] for i in range(n)}
    write_csv(tmp_path / "test.csv", cols)
    ok(fit_cmd(marths_bin, tmp_path / "test.csv", n, tmp_path / "rig.toml", tmp_path / "report", orders,
               ["--design-from", rig_file], outputs=",".join(f"x_{i + 1}" for i in range(n))))
    errs = entry_errors(rig_zpk(tmp_path / "rig.toml"), truth)
    print(f"\n{name}: (entry): max dB, max deg over 1-30 Hz, DC relative error")
    for key, (db, deg, dc) in sorted(errs.items()):
        print(f"  H{key[0]}{key[1]}: {db:.4f} dB, {deg:.4f} deg, {100 * dc:.4f} %")
    for key, (db, deg, dc) in errs.items():
        assert db <= TOL_DB and deg <= TOL_DEG and dc <= TOL_DC, (name, key, db, deg, dc)
    ok([marths_bin, "design", "--plant", tmp_path / "rig.toml", "--json", tmp_path / "d.json"])
    ok([marths_bin, "design", "--plant", rig_file, "--json", tmp_path / "d0.json"])
    d_id = json.loads((tmp_path / "d.json").read_text())
    d_rig = json.loads((tmp_path / "d0.json").read_text())
    print(f"{name}: gamma_min identified {d_id['gamma_min']:.5f}, rig {d_rig['gamma_min']:.5f}; delays (ms) "
          f"identified {np.array(d_id['delay_s']) * 1e3}, rig {np.array(d_rig['delay_s']) * 1e3}; default-rule "
          f"crossover multiple {d_id['weights']['crossover_multiple']} / {d_rig['weights']['crossover_multiple']}")
    assert d_id["weights"]["crossover_multiple"] == d_rig["weights"]["crossover_multiple"]
    assert abs(d_id["gamma_min"] - d_rig["gamma_min"]) <= 0.02 * d_rig["gamma_min"]
    assert np.max(np.abs(np.array(d_id["delay_s"]) - np.array(d_rig["delay_s"]))) <= 0.1e-3


# --------------------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def good_recording(nominal):
    return read_csv(nominal["dir"] / "test.csv")


def _bad(marths_bin, tmp_path, columns, expect, extra=(), inputs="u_1,u_2", rows=None):
    csv = tmp_path / "bad.csv"
    if rows is not None:
        csv.write_text(rows)
    else:
        write_csv(csv, columns)
    out, report = tmp_path / "rig.toml", tmp_path / "report"
    cmd = [marths_bin, "identify", "fit", csv, "--inputs", inputs, "--outputs", "x_meas_1,x_meas_2",
           "--order", ORDERS_MARTHS, "--out", out, "--report", report, *extra]
    proc = run(cmd)
    assert proc.returncode != 0, proc.stdout
    for word in expect:
        assert word in proc.stderr, (word, proc.stderr)
    assert not out.exists() and not report.exists(), "no output may be written on bad input"
    return proc.stderr


def test_bad_too_short(good_recording, marths_bin, tmp_path):
    short = {k: v[: 10 * 1024] for k, v in good_recording.items()}
    _bad(marths_bin, tmp_path, short, ["bad.csv", "too short for the band"], ["--band", BAND])


def test_bad_no_excitation_in_band(good_recording, marths_bin, tmp_path):
    _bad(marths_bin, tmp_path, good_recording, ["no excitation in the band", "u_1"], ["--band", "300:400"])


def test_bad_band_not_the_excitation_grid(good_recording, marths_bin, tmp_path):
    # F1 = 1 Hz picks 2 s segments, on which the 0.5 Hz excitation has a line at every bin.
    _bad(marths_bin, tmp_path, good_recording, ["bad.csv", "not on the even bins", "--lines all"], ["--band", "1:200"])


def test_bad_nan_sample(good_recording, marths_bin, tmp_path):
    cols = {k: v.copy() for k, v in good_recording.items()}
    cols["x_meas_2"][500] = np.nan
    _bad(marths_bin, tmp_path, cols, ["bad.csv", "row 502", "x_meas_2", "NaN"], ["--band", BAND])


def test_bad_missing_value_and_missing_row(good_recording, marths_bin, tmp_path):
    lines = ["time,u_1,u_2,x_meas_1,x_meas_2"] + [
        ",".join(f"{good_recording[c][k]:.17g}" for c in ("time", "u_1", "u_2", "x_meas_1", "x_meas_2"))
        for k in range(20000)]
    missing_value = lines.copy()
    missing_value[301] = missing_value[301].rsplit(",", 1)[0] + ","
    _bad(marths_bin, tmp_path, None, ["row 302", "missing value"], ["--band", BAND], rows="\n".join(missing_value))
    missing_row = lines[:1000] + lines[1001:]
    _bad(marths_bin, tmp_path, None, ["row 1001", "time"], ["--band", BAND], rows="\n".join(missing_row))


def test_bad_sample_time(good_recording, marths_bin, repo_root, tmp_path):
    _bad(marths_bin, tmp_path, good_recording, ["sample time", "--sample-time"],
         ["--band", BAND, "--sample-time", "0.001"])
    rig = (repo_root / "data/rigs/marths.toml").read_text().replace("sample_time = 0.0009765625",
                                                                   "sample_time = 0.001953125")
    (tmp_path / "slow.toml").write_text(rig)
    _bad(marths_bin, tmp_path, good_recording, ["slow.toml", "sample_time"],
         ["--band", BAND, "--design-from", tmp_path / "slow.toml"])


def test_bad_inputs_too_alike(good_recording, marths_bin, tmp_path):
    cols = {k: v.copy() for k, v in good_recording.items()}
    cols["u_2"] = 0.5 * cols["u_1"] + 1e-9 * np.sin(np.arange(cols["u_1"].size))
    _bad(marths_bin, tmp_path, cols, ["too alike", "condition number", "u_1", "u_2"], ["--band", BAND])


def test_bad_unknown_column(good_recording, marths_bin, tmp_path):
    _bad(marths_bin, tmp_path, good_recording, ["no column \"u_9\"", "time, u_1, u_2"], ["--band", BAND],
         inputs="u_1,u_9")


# --------------------------------------------------------------------------- Kobe tracking comparison
def _tracking_with(controller_fmu: Path, dist: Path, work: Path, marths_bin) -> dict:
    """dist/tracking.ssp (the benchmark's laboratory tracking Kobe x 0.4) with `controller_fmu`, a controller
    generated by `marths design --plant RIG --out DIR`, in place of marths_controller."""
    import shutil
    import zipfile

    import third_party as tp

    work.mkdir(parents=True)
    with zipfile.ZipFile(dist / "tracking.ssp") as z:
        z.extractall(work / "system")
    shutil.copy(controller_fmu, work / "system" / "resources" / "marths_controller.fmu")
    return tp.marths_run(marths_bin, work / "system" / "SystemStructure.ssd", work / "run", "--tracking")


def test_kobe_tracking_with_the_identified_design_is_that_of_the_nominal_design(nominal, marths_bin, repo_root,
                                                                               dist, tmp_path):
    """RCHP designed from the identified rig file and from data/rigs/marths.toml (each as the generated rig
    controller), each tracking Kobe on the benchmark's laboratory (dist/tracking.ssp): J2 and J3 of every
    actuator within 0.2 point of each other."""
    runs = {}
    for label, rig in (("identified", nominal["rig"]), ("nominal", repo_root / "data/rigs/marths.toml")):
        out = tmp_path / f"design_{label}"
        ok([marths_bin, "design", "--plant", rig, "--out", out], cwd=repo_root)
        (controller,) = out.glob("*_controller.fmu")
        runs[label] = _tracking_with(controller, Path(dist), tmp_path / label, marths_bin)["metrics"]["metrics"]
    print(f"\nKobe tracking, identified design: {runs['identified']}\n                 nominal design:    {runs['nominal']}")
    for key in ("J2_1", "J2_2", "J3_1", "J3_2"):
        assert abs(runs["identified"][key] - runs["nominal"][key]) <= 0.2, (key, runs)
