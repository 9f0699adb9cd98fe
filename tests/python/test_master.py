"""Tests of the Rust co-simulation master (`marths run`, `marths metrics`) against independent Python code.

1. A Python master (scripts/marths_peers/master.py: fmpy.fmi2.FMU2Slave, the SSD parsed here, the documented
   order plant -> ns -> controller -> ref) drives the same four FMU instances from dist/benchmark.ssp and must
   reproduce every recorded column of results.csv: default RCHP El Centro run with noise, an uncertain LQG run,
   the multi-rate run (--substeps 16) and the Jacobi coupling (against a Python Jacobi loop).
2. J1-J10 of `marths metrics --json` and of metrics.json equal a numpy implementation written from docs/benchmark.md
   (tests/python/oracle_metrics.py) on the CSV of a full El Centro RCHP run.
3. The El Centro RCHP run: J1 within one sample of zero, J2 more than 10 times below the open-loop run's.
4. The CLI's error messages and the atomic results write.

Run: cd <repo> && MARTHS_DIST=$PWD/dist MARTHS_BIN=$PWD/target/release/marths \
         .venv/bin/python -m pytest tests/python/test_master.py -q
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from marths_peers import master as om
import oracle_metrics as ometrics

REPO = Path(__file__).resolve().parents[2]
DT = 1.0 / 1024.0

# --------------------------------------------------------------------------- tolerances (all named here)
# Same FMUs, same calls, same arithmetic: bit-identical columns are expected; the test allows 1e-12 of each
# column's max |value| (a column that is identically zero must match exactly).
TRAJECTORY_RTOL = 1e-12
METRICS_RTOL = 1e-9  # J2, J3, J5-J10: Rust vs numpy (different summation order only)
# J1, J4: exactly equal (an integer lag times 1000/1024).
ONE_SAMPLE_MS = 1000.0 / 1024.0  # J1 resolution, 0.9766 ms
J2_OPEN_LOOP_FACTOR = 10.0  # RCHP J2 must be below open-loop J2 / 10
ERROR_EXIT_MAX_S = 5.0  # a run with an unusable output folder fails before simulating
RUN_TIMEOUT_S = 120


# --------------------------------------------------------------------------- fixtures and helpers
@pytest.fixture(scope="session")
def ssp(dist) -> Path:
    p = Path(dist) / "benchmark.ssp"
    if not p.is_file():
        pytest.fail(
            f"{p} missing: build it with `cd {REPO} && ./target/release/marths package --out dist` "
            "or point MARTHS_DIST at the folder that holds it.",
            pytrace=False,
        )
    return p


def _env():
    env = dict(os.environ)
    env["RUST_BACKTRACE"] = "0"  # messages without stack traces
    return env


def run_marths(marths_bin, args, timeout=RUN_TIMEOUT_S):
    cmd = [str(marths_bin), *map(str, args)]
    try:
        return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=timeout, env=_env())
    except subprocess.TimeoutExpired:
        pytest.fail(f"`{' '.join(cmd)}` did not finish within {timeout} s", pytrace=False)


def describe(proc) -> str:
    return f"`{' '.join(proc.args)}` exited with {proc.returncode}\nstdout:\n{proc.stdout[-3000:]}\nstderr:\n{proc.stderr[-3000:]}"


@pytest.fixture(scope="session")
def rust_run(marths_bin, ssp, tmp_path_factory):
    """rust_run(settings, duration=None) -> output folder of a successful `marths run` (cached)."""
    cache = {}

    def go(settings: om.RunSettings, duration=None) -> Path:
        args = ["run", "--quiet", "--system", ssp, *settings.cli_args()]
        if duration is not None:
            args += ["--duration", repr(float(duration))]
        key = tuple(map(str, args))
        if key not in cache:
            out = tmp_path_factory.mktemp("rust_run")
            proc = run_marths(marths_bin, [*args, "--out", out])
            if proc.returncode != 0:
                pytest.fail(describe(proc), pytrace=False)
            for f in ("results.csv", "metrics.json"):
                if not (out / f).is_file():
                    pytest.fail(f"{describe(proc)}\nsucceeded but wrote no {out / f}", pytrace=False)
            cache[key] = out
        return cache[key]

    return go


def results_files(folder: Path):
    """Files a (failed) run may have left in its output folder."""
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


# --------------------------------------------------------------------------- 1. trajectories
def test_ssp_embeds_the_dist_fmus(dist, ssp):
    """The Python master extracts the FMUs from benchmark.ssp (what the Rust master runs); they must be the
    files of dist/."""
    with zipfile.ZipFile(ssp) as z:
        for kind in ("controller", "plant", "structure"):
            name = f"marths_{kind}.fmu"
            assert z.read(f"resources/{name}") == (Path(dist) / name).read_bytes(), f"{ssp}: resources/{name} differs from {dist}/{name}"


CASES = {
    # (settings, duration s)
    "rchp-el-centro-noise-2s": (om.RunSettings(), 2.0),
    "lqg-uncertain-seed7-2s": (om.RunSettings(controller="lqg", uncertain=True, plant_seed=7), 2.0),
    "rchp-substeps16-0.5s": (om.RunSettings(substeps=16), 0.5),
    # RCHP under Jacobi coupling (every connection one step late; the controller reads its targets held).
    "rchp-jacobi-2s": (om.RunSettings(jacobi=True), 2.0),
}


@pytest.mark.parametrize("case", list(CASES))
def test_python_master_reproduces_rust_trajectories(case, rust_run, ssp):
    settings, duration = CASES[case]
    out = rust_run(settings, duration)
    cols = ometrics.read_results_csv(out / "results.csv")
    header = list(cols)
    n = len(cols["time"])
    assert n == round(duration / DT) + 1, f"{n} points for --duration {duration}"
    names, times, rows = om.run(ssp, settings, n)
    assert header == ["time", *names], "results.csv columns differ from every Real output of ns, plant, controller, ref (SSD order)"
    np.testing.assert_array_equal(cols["time"], np.array(times), err_msg="time column != k * dt")
    rows = np.array(rows)
    bad, exact = [], 0
    for j, name in enumerate(names):
        rust, py = cols[name], rows[:, j]
        dev = float(np.max(np.abs(rust - py)))
        scale = float(np.max(np.abs(rust)))
        exact += bool(np.array_equal(rust, py))
        if not (dev <= TRAJECTORY_RTOL * scale):
            k = int(np.argmax(np.abs(rust - py)))
            bad.append(f"{name}: max dev {dev:.3e} (scale {scale:.3e}) first at t = {cols['time'][k]} s")
    assert not bad, f"{case}: {len(bad)} of {len(names)} columns differ beyond {TRAJECTORY_RTOL} relative " \
                    f"({exact} bit-identical):\n" + "\n".join(bad)


def test_jacobi_divergence_point_matches(marths_bin, ssp, tmp_path):
    """A loop made unstable on purpose (a 0.5 s extrapolation horizon) under Jacobi coupling. The plant FMU
    answers the first read whose estimated strokes leave the coupler's kinematic range with fmi2Error and the
    reason, never with NaN: the Rust master stops with that message at the same communication point as the
    Python Jacobi loop, and leaves no results."""
    settings = om.RunSettings(jacobi=True, overrides=[("controller", "pe_delay_1", "0.5")])
    out = tmp_path / "jacobi"
    proc = run_marths(marths_bin, ["run", "--quiet", "--system", ssp, *settings.cli_args(), "--duration", "2", "--out", out])
    assert proc.returncode != 0, describe(proc)
    m = re.search(r"have no value at t = (\S+) s: the estimated strokes", proc.stderr)
    assert m, f"no 'have no value at t = ... s: the estimated strokes' in the message:\n{proc.stderr}"
    with om.PyMaster(ssp, settings) as pm:
        for _ in range(2049):
            try:
                pm.step()
            except FMICallException:
                break
        else:
            pytest.fail("the Python Jacobi loop did not stop within 2 s")
        # The failing read is the one after the step from pm.time() to the next point.
        assert float(m.group(1)) == pm.time() + om.DT, proc.stderr
    assert "results.csv" not in results_files(out) and not any(f.endswith(".partial") for f in results_files(out)), results_files(out)


# --------------------------------------------------------------------------- 2. metrics
def test_oracle_delay_convention():
    """The oracle's own check: a signal delayed by d samples gives J1 = d * 1000/1024 ms (positive = lags)."""
    rng = np.random.default_rng(5)
    x = rng.standard_normal(3000)
    for d in (-7, 0, 3, 40):
        y = np.zeros_like(x)
        if d >= 0:
            y[d:] = x[: len(x) - d]
        else:
            y[:d] = x[-d:]
        assert ometrics.delay_samples(x, y) == d
        assert ometrics.delay_ms(x, y) == d * 1000.0 / 1024.0
    # against np.correlate in full mode, restricted to |m| <= 1024
    lags, c = ometrics.xcorr(x, y)
    full = np.correlate(y, x, mode="full")  # index k <-> lag k - (N - 1)
    np.testing.assert_allclose(c, full[len(x) - 1 + lags], rtol=1e-12, atol=1e-9)


@pytest.fixture(scope="session")
def el_centro_rchp(rust_run):
    return rust_run(om.RunSettings())  # the whole record, 42,169 points


@pytest.fixture(scope="session")
def el_centro_open_loop(rust_run):
    return rust_run(om.RunSettings(controller="open-loop"))


def _compare_metrics(rust: dict, oracle: dict, what: str):
    assert set(rust) == set(oracle), f"{what}: keys differ: {sorted(set(rust) ^ set(oracle))}"
    bad = []
    for k in sorted(oracle):
        r, o = rust[k], oracle[k]
        if r is None:
            bad.append(f"{k}: Rust null, oracle {o}")
        elif k.startswith(("J1_", "J4_")):
            if r != o:
                bad.append(f"{k}: Rust {r} != oracle {o} (must be exact)")
        elif not abs(r - o) <= METRICS_RTOL * abs(o):
            bad.append(f"{k}: Rust {r} vs oracle {o} (rel {abs(r - o) / abs(o):.2e} > {METRICS_RTOL})")
    assert not bad, f"{what}:\n" + "\n".join(bad)


def test_metrics_match_numpy_oracle(el_centro_rchp, marths_bin):
    csv = el_centro_rchp / "results.csv"
    cols = ometrics.read_results_csv(csv)
    assert len(cols["time"]) == 42169, "the El Centro run has 42,169 points (round(t_end / dt) + 1)"
    oracle = ometrics.metrics(cols)
    proc = run_marths(marths_bin, ["metrics", csv, "--json"])
    assert proc.returncode == 0, describe(proc)
    printed = json.loads(proc.stdout)
    realizability = printed.pop("realizability")
    _compare_metrics(printed, oracle, "marths metrics --json")
    run_json = json.loads((el_centro_rchp / "metrics.json").read_text())
    _compare_metrics(run_json["metrics"], oracle, "metrics.json of the run")
    assert run_json["realizability"] == realizability
    _check_realizability(cols, realizability)


def _check_realizability(cols: dict, r: dict):
    """Peak |V|, time beyond 3.8 V and the command's RMS above 100 Hz against numpy: the command from the
    voltage by docs/benchmark.md's formula, its spectrum by numpy.fft.rfft at the record's own length (marths
    zero-pads to a power of two: the two band energies agree within 3 %)."""
    v2d, offset, corr = (7.4921, 7.3907), (0.0092, -0.0059), (1.053, 1.055)
    for i in (0, 1):
        v = np.asarray(cols[f"plant.v_{i + 1}"])
        assert r[f"peak_v_{i + 1}"] == np.max(np.abs(v))
        assert r[f"time_beyond_limit_s_{i + 1}"] == pytest.approx(np.count_nonzero(np.abs(v) > 3.8) * DT, abs=1e-12)
        u = corr[i] * (v2d[i] * v + offset[i])
        x = u - u.mean()
        spectrum = np.fft.rfft(x)
        f = np.fft.rfftfreq(len(x), DT)
        weight = np.where((f == 0) | (f == 512.0), 1.0, 2.0)
        hf = math.sqrt(np.sum(weight[f > 100] * np.abs(spectrum[f > 100]) ** 2) / len(x) ** 2)
        assert r[f"hf_rms_mm_{i + 1}"] == pytest.approx(hf, rel=0.03), (i, r, hf)
        assert r[f"rms_mm_{i + 1}"] == pytest.approx(math.sqrt(np.mean(u**2)), rel=1e-9)
    assert r["realizable"] == (max(r["peak_v_1"], r["peak_v_2"]) <= 3.8)


def test_results_units_sidecar_matches_the_model_descriptions(el_centro_rchp, dist):
    """results.units.json names every column of results.csv with the unit its FMU's modelDescription.xml gives
    (read by fmpy), and time in s."""
    from fmpy import read_model_description

    header = (el_centro_rchp / "results.csv").read_text().split("\n", 1)[0].split(",")
    units = json.loads((el_centro_rchp / "results.units.json").read_text())
    assert set(units) == set(header) and len(units) == len(header)
    assert units["time"] == "s"
    fmu_of = {"ns": "marths_structure", "ref": "marths_structure", "plant": "marths_plant",
              "controller": "marths_controller"}
    mds = {f: {v.name: v for v in read_model_description(str(dist / f"{f}.fmu")).modelVariables}
           for f in set(fmu_of.values())}
    for column in header[1:]:
        instance, name = column.split(".", 1)
        assert units[column] == (mds[fmu_of[instance]][name].unit or ""), column
    assert (units["ns.x"], units["ns.x2"], units["plant.f_x"]) == ("mm", "m", "N")


# --------------------------------------------------------------------------- 3. performance of the loop
def test_rchp_el_centro_delay_within_one_sample(el_centro_rchp):
    m = json.loads((el_centro_rchp / "metrics.json").read_text())["metrics"]
    for a in ("1", "2"):
        assert abs(m[f"J1_{a}"]) <= ONE_SAMPLE_MS * (1 + 1e-12), f"J1_{a} = {m[f'J1_{a}']} ms"


def test_rchp_j2_tenfold_below_open_loop(el_centro_rchp, el_centro_open_loop):
    rchp = json.loads((el_centro_rchp / "metrics.json").read_text())["metrics"]
    ol = json.loads((el_centro_open_loop / "metrics.json").read_text())["metrics"]
    for a in ("1", "2"):
        assert rchp[f"J2_{a}"] * J2_OPEN_LOOP_FACTOR < ol[f"J2_{a}"], f"actuator {a}: RCHP J2 {rchp[f'J2_{a}']} %, open loop {ol[f'J2_{a}']} %"


# --------------------------------------------------------------------------- 4. CLI errors
def _fails(proc, *patterns):
    assert proc.returncode != 0, describe(proc)
    text = proc.stderr + proc.stdout
    for p in patterns:
        assert re.search(p, text), f"message lacks {p!r}:\n{describe(proc)}"
    assert "panicked" not in text, describe(proc)


@pytest.mark.parametrize("kind", ["garbage", "truncated"])
def test_corrupt_system_file_is_named(kind, marths_bin, ssp, tmp_path):
    bad = tmp_path / f"{kind}.ssp"
    if kind == "garbage":
        bad.write_bytes(bytes(range(256)) * 7)
    else:
        data = ssp.read_bytes()
        bad.write_bytes(data[: len(data) // 2])
    out = tmp_path / "out"
    proc = run_marths(marths_bin, ["run", "--quiet", "--system", bad, "--duration", "0.1", "--out", out])
    _fails(proc, re.escape(str(bad)))
    assert "results.csv" not in results_files(out)


def test_unknown_parameter_is_named(marths_bin, ssp, tmp_path):
    proc = run_marths(marths_bin, ["run", "--quiet", "--system", ssp, "--duration", "0.1", "--set", "controller.no_such_param=1", "--out", tmp_path / "o"])
    _fails(proc, r"no_such_param")


def test_non_real_value_is_rejected(marths_bin, ssp, tmp_path):
    proc = run_marths(marths_bin, ["run", "--quiet", "--system", ssp, "--duration", "0.1", "--set", "controller.gamma_factor=abc", "--out", tmp_path / "o"])
    _fails(proc, r"gamma_factor", r"'abc'", r"not a Real")


def test_missing_record_is_named(marths_bin, ssp, tmp_path):
    proc = run_marths(marths_bin, ["run", "--quiet", "--system", ssp, "--record", "/nonexistent.csv", "--out", tmp_path / "o"])
    _fails(proc, r"/nonexistent\.csv")


def test_non_monotonic_record_names_the_line(marths_bin, ssp, tmp_path):
    rec = tmp_path / "bad_record.csv"
    rec.write_text("time_s,accel_m_per_s2\n0.0,0.0\n0.01,0.1\n0.005,0.2\n0.02,0.0\n")  # line 4 goes back
    proc = run_marths(marths_bin, ["run", "--quiet", "--system", ssp, "--record", rec, "--out", tmp_path / "o"])
    _fails(proc, re.escape(str(rec)) + r":4\b")


def _read_only_folder(tmp_path):
    """An existing folder in which no file can be created (chmod for non-root; /proc/sys for root)."""
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    for cand in (d, Path("/proc/sys")):
        if not cand.is_dir():
            continue
        try:
            (cand / ".probe").write_bytes(b"")
        except OSError:
            return cand
        (cand / ".probe").unlink()
    return None


@pytest.mark.parametrize("where", ["under-a-file", "read-only-folder"])
def test_unwritable_output_fails_fast(where, marths_bin, ssp, tmp_path):
    if where == "under-a-file":
        f = tmp_path / "a_file"
        f.write_text("x")
        out = f / "sub"  # like /etc/hostname/sub
    else:
        out = _read_only_folder(tmp_path)
        if out is None:
            pytest.skip("no read-only folder available on this machine")
    t0 = time.monotonic()
    proc = run_marths(marths_bin, ["run", "--quiet", "--system", ssp, "--out", out])  # the whole record
    elapsed = time.monotonic() - t0
    try:
        _fails(proc, re.escape(str(out)), r"not writable|cannot create")
        assert elapsed < ERROR_EXIT_MAX_S, f"took {elapsed:.1f} s: the output folder must be checked before simulating"
    finally:
        if (tmp_path / "ro").is_dir():
            (tmp_path / "ro").chmod(0o755)


FAILING_RUNS = {
    # a horizon of 0.5 s instead of 0.005 s: the extrapolation blows the loop up within a few samples
    "diverging-pe-horizon": ["--set", "controller.pe_delay_1=0.5", "--duration", "2"],
    # the same horizon under Jacobi coupling
    "diverging-jacobi": ["--jacobi", "--set", "controller.pe_delay_1=0.5", "--duration", "2"],
    # 2 points (--duration 0.001): J1-J10 need 3 samples, the run fails after simulating
    "too-short-for-metrics": ["--duration", "0.001"],
}


@pytest.mark.parametrize("case", list(FAILING_RUNS))
def test_failing_run_leaves_no_results(case, marths_bin, ssp, tmp_path):
    out = tmp_path / "out"
    proc = run_marths(marths_bin, ["run", "--quiet", "--system", ssp, *FAILING_RUNS[case], "--out", out])
    assert proc.returncode != 0, describe(proc)
    left = results_files(out)
    assert not [f for f in left if f.startswith("results") or f.endswith(".partial")], \
        f"a failed run (exit {proc.returncode}) left {left} in {out}\nstderr:\n{proc.stderr}"


@pytest.mark.parametrize("case", ["diverging-pe-horizon", "diverging-jacobi"])
def test_diverging_run_says_when_it_stopped(case, marths_bin, ssp, tmp_path):
    """A run that blows up must say at what time it stopped (run.rs: '... became NaN at t = ... s: the loop is
    unstable'), whichever call first meets the non-finite value."""
    proc = run_marths(marths_bin, ["run", "--quiet", "--system", ssp, *FAILING_RUNS[case], "--out", tmp_path / "o"])
    _fails(proc, r"t = [0-9.e+-]+ ?s")
