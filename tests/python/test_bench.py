"""`marths bench --quick` and `marths realtime`: what they print and write is complete and consistent.

No timing is asserted (the machine is shared): the bench must run every peer on the shipped system or say why
not, every peer's outputs after its last point must equal the Rust master's (same coupling, the tolerance of
that peer), the plain fmpy loop must make the 11 FMI calls per point it is described with, and every ratio and
target verdict must follow from the numbers next to it. `marths realtime` must refuse a real-time option it
cannot have (an error naming it) unless told --best-effort, and then say in its report that it was not in
effect.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PEERS = ["rust-gauss-seidel", "rust-jacobi", "plain-fmpy", "generic-pymaster", "libcosim", "libcosim-observer",
         "ecos", "ecos-csv"]
LABELS = ["Rust master, dependency order", "Rust master, Jacobi", "plain fmpy loop",
          "generic SSP-driven Python master", "libcosim, no observer", "libcosim, time-series observer",
          "Ecos, no CSV", "Ecos, with CSV"]
COUNTERPART = {"plain-fmpy": "rust-gauss-seidel", "generic-pymaster": "rust-gauss-seidel",
               "libcosim": "rust-jacobi", "libcosim-observer": "rust-jacobi", "ecos": "rust-jacobi",
               "ecos-csv": "rust-jacobi", "rust-gauss-seidel": "rust-gauss-seidel", "rust-jacobi": "rust-jacobi"}
TIMEOUT_S = 600


def run(cmd, **kw):
    env = dict(os.environ, RUST_BACKTRACE="0")
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=TIMEOUT_S, cwd=REPO,
                          env=env, **kw)


@pytest.fixture(scope="module")
def quick_bench(marths_bin, dist, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    proc = run([marths_bin, "bench", "--quick", "--realtime", "0", "--trials", "2", "--system",
                Path(dist) / "benchmark.ssp", "--python", sys.executable, "--json", out])
    assert proc.returncode == 0, f"marths bench --quick failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc.stdout, json.loads(out.read_text())


def test_every_peer_ran_on_the_same_system_and_computed_the_same(quick_bench):
    text, report = quick_bench
    peers = {p["peer"]: p for p in report["peers"]["peers"]}
    assert list(peers) == PEERS
    for key, label in zip(PEERS, LABELS):
        p = peers[key]
        assert "not_measured" not in p, f"{key} did not run: {p.get('not_measured')}"
        assert f"| {label} |" in text, f"no row for {label}"
        b = p["block_mean"]
        assert b["n"] >= 4 and 0 < b["min_s"] <= b["median_s"] <= b["max_s"] and math.isfinite(b["max_s"]), (key, b)
        check = p["check"]
        if key == "ecos":
            assert "noCsv" in check["not_checked"]
            continue
        assert check["ok"], f"{key}: outputs differ from the Rust master's: {check['failures']}"
        assert check["against"] == COUNTERPART[key]
        assert check["compared"] >= 18, check
    # The dependency-ordered Python loops compute in binary64 in the Rust master's order: bit for bit.
    for key in ("plain-fmpy", "generic-pymaster"):
        assert peers[key]["check"]["max_abs_dev"] == 0.0, peers[key]["check"]
    assert set(peers["plain-fmpy"]["check"]["not_compared"]) == {"plant.v_1", "plant.v_2"}
    assert peers["plain-fmpy"]["calls_per_point"] == {"getReal": 4, "setReal": 3, "doStep": 4}
    assert sum(peers["generic-pymaster"]["calls_per_point"].values()) == 13
    # Per-point times exist where the loop is ours, and only there.
    for key, p in peers.items():
        per_point = key.startswith("rust") or key in ("plain-fmpy", "generic-pymaster")
        assert (p["point"] is not None) == per_point, key


def test_ratios_and_targets_follow_from_the_numbers(quick_bench):
    _, report = quick_bench
    peers = {p["peer"]: p for p in report["peers"]["peers"]}
    ratios = {(r["peer"], r["rust"]): r for r in report["peers"]["ratios"]}
    for key in PEERS[2:]:
        for rust in PEERS[:2]:
            r = ratios[(key, rust)]
            expected = peers[key]["block_mean"]["median_s"] / peers[rust]["block_mean"]["median_s"]
            assert r["block"] == pytest.approx(expected, rel=1e-12)
            if peers[key]["point"] is not None:
                assert r["point"] == pytest.approx(peers[key]["point"]["median_s"] / peers[rust]["point"]["median_s"],
                                                   rel=1e-12)
    targets = {t["target"]: t for t in report["targets"]}
    lab = targets["lab_point_median_s"]
    assert lab["bound"] == 1.5e-6 and lab["measured"] == report["step"]["stats"]["median_s"]
    assert lab["met"] == (lab["measured"] <= lab["bound"])
    for name, (peer, rust, bound) in {"plain_fmpy_over_rust_gauss_seidel": ("plain-fmpy", "rust-gauss-seidel", 15.0),
                                      "libcosim_over_rust_jacobi": ("libcosim", "rust-jacobi", 10.0)}.items():
        t = targets[name]
        assert t["bound"] == bound and t["measured"] == ratios[(peer, rust)]["block"]
        assert t["met"] == (t["measured"] >= bound)


def realtime(marths_bin, dist, *args):
    return run([marths_bin, "realtime", "--system", Path(dist) / "benchmark.ssp", "--duration", "0.2", *args])


def test_realtime_refuses_an_option_it_cannot_have_unless_best_effort(marths_bin, dist, tmp_path):
    proc = realtime(marths_bin, dist, "--fifo", "0")
    assert proc.returncode != 0
    assert "--fifo" in proc.stderr and "outside SCHED_FIFO's range" in proc.stderr, proc.stderr
    absent = next(c for c in range(1024) if c not in os.sched_getaffinity(0))
    proc = realtime(marths_bin, dist, "--cpu", absent)
    assert proc.returncode != 0 and f"CPU {absent} is not among the CPUs" in proc.stderr, proc.stderr
    proc = realtime(marths_bin, dist, "--compare")
    assert proc.returncode != 0 and "--compare" in proc.stderr, proc.stderr

    out = tmp_path / "rt.json"
    proc = realtime(marths_bin, dist, "--fifo", "0", "--best-effort", "--json", out)
    assert proc.returncode == 0, proc.stderr
    assert "warning: --fifo" in proc.stderr
    assert "NOT IN EFFECT" in proc.stdout
    session = json.loads(out.read_text())
    (mode,) = session["modes"]
    fifo = mode["setup"]["fifo"]
    assert mode["with_options"] and fifo["requested"] and not fifo["applied"]
    assert "outside SCHED_FIFO's range" in fifo["reason"], fifo
    assert mode["report"]["points"] == round(0.2 * 1024)


def test_realtime_compare_runs_both_modes_in_alternating_segments(marths_bin, dist, tmp_path):
    cpu = min(os.sched_getaffinity(0))
    out = tmp_path / "rt.json"
    proc = realtime(marths_bin, dist, "--cpu", cpu, "--compare", "--segment", "0.1", "--json", out)
    assert proc.returncode == 0, proc.stderr
    session = json.loads(out.read_text())
    without, with_options = session["modes"]
    assert (without["with_options"], with_options["with_options"]) == (False, True)
    assert without["setup"] is None and with_options["setup"]["cpu"]["applied"]
    points, segment = round(0.2 * 1024), session["segment_points"]
    for m in (without, with_options):
        r = m["report"]
        assert r["points"] == points and r["latency"]["n"] == points
        assert len(m["segment_misses"]) == math.ceil(points / segment) and sum(m["segment_misses"]) == r["misses"]
        assert 0 <= r["misses"] <= points
    assert "| without real-time options |" in proc.stdout and "| with the real-time options |" in proc.stdout
