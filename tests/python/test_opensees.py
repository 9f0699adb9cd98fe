"""OpenSees drives the virtual laboratory through `marths serve` (docs/opensees.md).

* The OpenSees frame of examples/opensees/frame.py, with the specimen modelled as an ordinary
  element, has the first three natural frequencies of the models computed here from the shipped
  matrices (within 1 %): the ideal physical substructure gives the 29-equation reference frame, the
  specimen's condensed stiffness the numerical substructure plus that stiffness.
* With the ideal physical substructure its El Centro x 0.4 response is `marths run`'s reference
  structure's (explicit against implicit Newmark, and the small rotary inertia the explicit
  integrator needs: within 1.5 % normalised RMS; with AlphaOS, which is the reference's own
  integrator on a linear model, to rounding).
* With a genericClient element served by `marths serve` (RCHP) it runs the whole record; its
  storeys differ from the reference by what `marths run`'s J8 says for RCHP (the same laboratory
  behind the same partition; within half a point). Without sensor noise RCHP tracks as in
  `marths run --no-noise` (J1 within one sample of zero, the same J1, J2 and J3 within 0.05).
* Bad input (a wrong handshake, an unknown action, a truncated message, a NaN displacement, a
  step that is not whole samples, a disconnect in mid-step, a second client) is logged with what
  and where, the connection is closed, the recording kept, and the server goes on serving.
"""
from __future__ import annotations

import json
import os
import re
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "examples" / "opensees"))

import frame  # noqa: E402

DT = 1.0 / 1024.0
CLIENT_SIZES = (2, 2, 2, 0, 1, 0, 0, 0, 2, 0, 256)
STOREYS = ["x2", "theta2", "x3", "theta3"]


def nrmse(a, b):
    """100 std(a - b) / std(b), as J8 (docs/benchmark.md)."""
    return 100.0 * np.std(np.asarray(a) - np.asarray(b), ddof=1) / np.std(b, ddof=1)


def condensed_frequencies(K, M, count=3):
    """First natural frequencies (rad/s) of K, M with the massless equations condensed out."""
    m = np.diag(M)
    a, b = m > 0, m <= 0
    Kc = K[np.ix_(a, a)] - K[np.ix_(a, b)] @ np.linalg.solve(K[np.ix_(b, b)], K[np.ix_(b, a)])
    return np.sqrt(sl.eigh(Kc, np.diag(m[a]), eigvals_only=True)[:count])


@pytest.fixture(scope="module")
def ops():
    return frame.import_opensees()


class Server:
    """`marths serve` on a free loopback port, its log collected."""

    def __init__(self, marths_bin, out, *args):
        self.out = Path(out)
        self.log_path = self.out.parent / f"{self.out.name}.log"
        self.log = open(self.log_path, "w+")
        self.proc = subprocess.Popen(
            [str(marths_bin), "serve", "--port", "0", "--out", str(out), *args],
            cwd=REPO, stderr=self.log, stdout=subprocess.DEVNULL)
        deadline = time.time() + 120
        while time.time() < deadline:
            m = re.search(r"listening on 127\.0\.0\.1:(\d+)", self.text())
            if m:
                self.port = int(m.group(1))
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        raise AssertionError(f"marths serve did not start:\n{self.text()}")

    def text(self):
        self.log.flush()
        return self.log_path.read_text()

    def wait_log(self, pattern, timeout=30):
        deadline = time.time() + timeout
        while time.time() < deadline:
            if re.search(pattern, self.text()):
                return
            time.sleep(0.05)
        raise AssertionError(f"no log line matching {pattern!r}:\n{self.text()}")

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=30)
        self.log.close()


def connect(port, sizes=CLIENT_SIZES):
    s = socket.create_connection(("127.0.0.1", port), timeout=30)
    s.sendall(struct.pack("11i", *sizes))
    return s


def request(action, disp=(0.0, 0.0), t=0.0, data_size=256):
    v = np.zeros(data_size)
    v[0], v[1], v[2], v[7] = action, disp[0], disp[1], t
    return v.tobytes()


def recv_doubles(s, n=256):
    b = b""
    while len(b) < 8 * n:
        chunk = s.recv(8 * n - len(b))
        if not chunk:
            raise AssertionError("the server closed the connection")
        b += chunk
    return np.frombuffer(b, dtype=np.float64)


def closed(s):
    """True when the server has closed the connection (EOF within the timeout)."""
    s.settimeout(10)
    try:
        return s.recv(1) == b""
    except ConnectionResetError:
        return True


def test_opensees_frame_has_the_reference_models_frequencies(ops):
    ref_K = np.loadtxt(REPO / "data/frame/REF_K_matrix_29dof.csv", delimiter=",")
    ref_M = np.loadtxt(REPO / "data/frame/REF_M_matrix_29dof.csv", delimiter=",")
    for integrator in frame.INTEGRATORS:
        for specimen in ["ideal", "specimen"]:
            frame.build(ops, specimen, integrator=integrator)
            got = frame.frequencies(ops, 3)
            ops.wipe()
            if specimen == "ideal":
                expected = condensed_frequencies(ref_K, ref_M)
            else:
                K, _, M, _ = frame.assembled(specimen, rotary_inertia=0.0)
                expected = condensed_frequencies(K, M)
            print(f"{integrator}, {specimen}: OpenSees {got} rad/s, reference model {expected} "
                  f"rad/s, {100 * (got / expected - 1)} %")
            np.testing.assert_allclose(got, expected, rtol=0.01)


def marths_run_with(marths_bin, out, *args):
    subprocess.run([str(marths_bin), "run", "--controller", "rchp", "--quiet", "--out", str(out),
                    *args], cwd=REPO, check=True, capture_output=True, timeout=900)
    data = np.genfromtxt(out / "results.csv", delimiter=",", names=True)
    return data, json.loads((out / "metrics.json").read_text())["metrics"]


@pytest.fixture(scope="module")
def marths_run(marths_bin, tmp_path_factory):
    """`marths run` with RCHP under El Centro x 0.4: its recording and J1-J10."""
    return marths_run_with(marths_bin, tmp_path_factory.mktemp("run"))


@pytest.fixture(scope="module")
def opensees_reference(ops):
    """The OpenSees frame with the ideal substructure under NewmarkExplicit: the reference
    response for the hybrid run's J8."""
    nodes, MN = frame.build(ops, "ideal")
    resp, _ = frame.run(ops, nodes, MN)
    ops.wipe()
    return resp


def test_opensees_frame_with_the_ideal_substructure_gives_the_reference_response(
        ops, marths_run, opensees_reference):
    data, _ = marths_run
    # AlphaOS with alpha = 1 on a linear model is Newmark's average acceleration with the exact
    # stiffness, the reference structure's own integrator: equal to rounding.
    nodes, MN = frame.build(ops, "ideal", integrator="alpha-os")
    alpha_os, _ = frame.run(ops, nodes, MN, integrator="alpha-os")
    ops.wipe()
    for name in STOREYS:
        ref = data[f"ref{name}"]
        e_os = nrmse(alpha_os[name], ref)
        e_explicit = nrmse(opensees_reference[name], ref)
        print(f"{name}: AlphaOS {e_os:.2e} %, NewmarkExplicit {e_explicit:.3f} % against "
              f"marths run's reference structure")
        assert e_os < 1e-6, name
        # NewmarkExplicit: the rotary inertia lowers the second frequency by 0.5 %, a phase
        # drift of about 0.9 % RMS over the record.
        assert e_explicit < 1.5, name


def hybrid_run(marths_bin, tmp_path, *serve_args):
    """`marths serve` (RCHP) and the OpenSees frame with a genericClient element on the whole
    record: OpenSees's response, the server's recording and metrics, the wall time."""
    server = Server(marths_bin, tmp_path / "serve", "--controller", "rchp", "--once", *serve_args)
    try:
        out = tmp_path / "hybrid.csv"
        start = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, str(REPO / "examples/opensees/frame.py"), "--specimen", "client",
             "--port", str(server.port), "--out", str(out)],
            cwd=REPO, capture_output=True, text=True, timeout=1800)
        wall = time.perf_counter() - start
        assert proc.returncode == 0, proc.stdout + proc.stderr
        server.proc.wait(timeout=60)
        log = server.text()
    finally:
        server.stop()
    print(proc.stdout.strip())
    print(log)
    m = json.loads((tmp_path / "serve" / "metrics.json").read_text())
    steps = int(round(frame.record("el-centro")[0][-1] / DT))
    assert m["completed"] and m["samples"] == steps + 1, m
    hybrid = np.genfromtxt(out, delimiter=",", names=True)
    lab = np.genfromtxt(tmp_path / "serve" / "results.csv", delimiter=",", names=True)
    assert len(hybrid) == len(lab) == steps + 1
    # The laboratory's trial is OpenSees's interface motion, sample for sample.
    np.testing.assert_allclose(lab["clientx"], hybrid["x"] / 1000.0, atol=1e-12)
    np.testing.assert_allclose(lab["clienttheta"], hybrid["theta"], atol=1e-12)
    speed = steps * DT / wall
    print(f"hybrid run: {steps * DT:.2f} s of record in {wall:.1f} s ({speed:.2f} x real time); "
          f"server {m['server_time_per_sample_ms']:.4f} ms per sample, "
          f"{1000 * wall / steps:.4f} ms per step in all")
    assert speed > 0.5, f"the hybrid run took {wall:.1f} s for {steps * DT:.1f} s of record"
    return hybrid, m


def test_opensees_drives_the_laboratory_through_marths_serve(
        marths_bin, marths_run, opensees_reference, tmp_path):
    _, run_metrics = marths_run
    hybrid, m = hybrid_run(marths_bin, tmp_path)
    # The storeys against the reference: J8 of the hybrid run against marths run's J8. Both put
    # the same laboratory (specimen, actuators, sensor noise, RCHP) behind the same partition;
    # they differ in the integrator (explicit against implicit Newmark, the rotary inertia) and
    # in m_j6 (the specimen's dynamic moment on joint 6, which the element's two DOFs do not
    # carry): within half a point.
    for name in STOREYS:
        j8 = nrmse(hybrid[name], opensees_reference[name])
        print(f"J8 {name}: hybrid {j8:.3f} %, marths run {run_metrics[f'J8_{name}']:.3f} %")
        assert abs(j8 - run_metrics[f"J8_{name}"]) < 0.5, name
    for k in ["J1_1", "J1_2", "J2_1", "J2_2", "J3_1", "J3_2"]:
        print(f"{k}: hybrid {m[k]:.4f}, marths run {run_metrics[k]:.4f}")
    # With sensor noise the explicit integrator answers a noisy force one sample later than the
    # implicit one (its trial at t_k is predicted from t_k-1), which moves the flat peak of the
    # cross-correlation: J1 within two samples, J2 within 1.5 points of marths run's.
    for i in (1, 2):
        assert abs(m[f"J1_{i}"]) <= 2000 * DT + 1e-9, m
        assert abs(m[f"J2_{i}"] - run_metrics[f"J2_{i}"]) < 1.5, m


def test_without_noise_the_hybrid_run_tracks_as_marths_run(marths_bin, tmp_path):
    _, run_metrics = marths_run_with(marths_bin, tmp_path / "run", "--no-noise")
    _, m = hybrid_run(marths_bin, tmp_path, "--no-noise")
    for k in ["J1_1", "J1_2", "J2_1", "J2_2", "J3_1", "J3_2"]:
        print(f"{k}: hybrid {m[k]:.4f}, marths run {run_metrics[k]:.4f}")
    for i in (1, 2):
        # RCHP: J1 within one sample of zero, as marths run's.
        assert abs(m[f"J1_{i}"]) <= 1000 * DT + 1e-9, m
        assert m[f"J1_{i}"] == run_metrics[f"J1_{i}"]
        assert abs(m[f"J2_{i}"] - run_metrics[f"J2_{i}"]) < 0.05
        assert abs(m[f"J3_{i}"] - run_metrics[f"J3_{i}"]) < 0.05


def test_bad_input_is_logged_closed_and_the_server_keeps_serving(marths_bin, tmp_path):
    server = Server(marths_bin, tmp_path / "serve")
    try:
        # A wrong handshake: three trial displacements.
        s = connect(server.port, (3, 0, 0, 0, 1, 0, 0, 0, 3, 0, 256))
        assert closed(s)
        server.wait_log(r"handshake refused: the element has 3 trial displacements")
        # An unknown action.
        s = connect(server.port)
        s.sendall(request(7.0))
        assert closed(s)
        server.wait_log(r"message 1 at t = 0 s: unknown action 7")
        # A NaN displacement after two good steps: the recording of the two is kept.
        s = connect(server.port)
        for k in range(3):
            s.sendall(request(3.0, (1e-4 * k, 0.0), k * DT))
            s.sendall(request(10.0))
            f = recv_doubles(s)
            s.sendall(request(5.0))
        s.sendall(request(3.0, (float("nan"), 0.0), 3 * DT))
        assert closed(s)
        server.wait_log(r"trial displacement 1 \(horizontal\) is NaN")
        server.wait_log(r"3 samples \(0\.001953125 s\) recorded")
        rec = np.genfromtxt(tmp_path / "serve" / "results.csv", delimiter=",", names=True)
        assert len(rec) == 3 and rec["clientx"][2] == pytest.approx(2e-4)
        assert np.isfinite(f).all()
        # A step that is not whole samples.
        s = connect(server.port)
        s.sendall(request(3.0, (0.0, 0.0), 0.0))
        s.sendall(request(3.0, (0.0, 0.0), 0.5 * DT))
        assert closed(s)
        server.wait_log(r"0\.5 samples after the first trial")
        # A truncated message, then a disconnect in mid-step.
        s = connect(server.port)
        s.sendall(request(3.0)[:100])
        s.shutdown(socket.SHUT_WR)
        assert closed(s)
        server.wait_log(r"message 1 ended after 100 of 2048 bytes")
        s = connect(server.port)
        s.sendall(request(3.0, (0.0, 0.0), 0.0))
        s.sendall(request(3.0, (1e-4, 0.0), DT))
        s.close()
        server.wait_log(r"disconnected in mid-step")
        # A second client while one is connected, then the first goes on.
        first = connect(server.port)
        first.sendall(request(13.0))
        k = recv_doubles(first)
        second = connect(server.port)
        assert closed(second)
        server.wait_log(r"refused: another client is being served")
        # The initial stiffness is the specimen's condensed stiffness.
        f5 = json.loads((REPO / "data/benchmark_constants.json").read_text())["physical_frame_5dof"]
        K5, G = np.array(f5["K5"]), np.array(f5["condensation_G(-inv(Koo)Kot)"])
        np.testing.assert_allclose(k[:4].reshape(2, 2), K5[:2, :2] + K5[:2, 2:] @ G, rtol=1e-12)
        first.sendall(request(99.0))
        assert closed(first)
        server.wait_log(r"shut down by the client")
        assert server.proc.poll() is None, "the server stopped"
    finally:
        server.stop()
