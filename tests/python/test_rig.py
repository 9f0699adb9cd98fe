"""The RCHP design of a rig file (`marths design --plant RIG --json`, crates/rig) against an independent
computation: the rig file read here with tomllib, the plant realised entry by entry with scipy (zpk2ss) and
reduced by a square-root balanced truncation, the shaped plant W2 G W1, the Glover-McFarlane Riccati
equations solved by scipy (tests/python/oracle_design.py) for gamma_min, and the final controller
K = -(W1 Ks W2) evaluated at the frequencies the JSON gives.

Tolerances: gamma_min to 1e-4 relative; the controller's frequency response to 1e-6 relative (of the largest
entry's magnitude at that frequency); the default weighting rule's weights recomputed here to 1e-6."""
from __future__ import annotations

import json
import subprocess
import tomllib

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig

import oracle_design as od

RIGS = ["marths", "single", "three", "identified"]


def _roots(values, scale):
    out = []
    for r in values:
        if isinstance(r, list):
            out += [complex(r[0], abs(r[1])) * scale, complex(r[0], -abs(r[1])) * scale]
        else:
            out.append(complex(r * scale, 0.0))
    return np.array(out, dtype=complex)


def _entry_ss(e, scale) -> od.SS:
    if "num" in e:
        a, b, c, d = sig.tf2ss(e["num"], e["den"])
    else:
        z, p = _roots(e.get("zeros", []), scale), _roots(e.get("poles", []), scale)
        if "gain" in e:
            k = e["gain"]
        else:  # H(0) = k prod(-z) / prod(-p)
            k = e["dc_gain"] * np.prod(-p).real / np.prod(-z).real
        a, b, c, d = sig.zpk2ss(z, p, k)
    return od.ss(a, b, c, d)


def _minimal(sys: od.SS, tol=1e-9) -> od.SS:
    """Square-root balanced truncation with eigenvalue factors of the Gramians (they may be singular)."""
    wc = sla.solve_continuous_lyapunov(sys.a, -sys.b @ sys.b.T)
    wo = sla.solve_continuous_lyapunov(sys.a.T, -sys.c.T @ sys.c)

    def factor(m):
        lam, v = np.linalg.eigh(0.5 * (m + m.T))
        return v * np.sqrt(np.clip(lam, 0.0, None))

    lc, lo = factor(wc), factor(wo)
    u, hsv, vt = np.linalg.svd(lo.T @ lc)
    r = int(np.sum(hsv > tol * hsv[0]))
    s = np.sqrt(hsv[:r])
    t = (u[:, :r] / s).T @ lo.T
    tinv = lc @ vt[:r].T / s
    return od.SS(t @ sys.a @ tinv, t @ sys.b, sys.c @ tinv, sys.d)


def plant_of(rig: dict) -> od.SS:
    n, p = rig["actuators"], rig["plant"]
    if p["form"] == "state-space":
        d = p.get("d", np.zeros((n, n)))
        return _minimal(od.ss(p["a"], p["b"], p["c"], d))
    scale = 2 * np.pi if p.get("frequency_unit", "rad/s") == "Hz" else 1.0
    entries = {(e["output"] - 1, e["input"] - 1): _entry_ss(e, scale) for e in p["entry"]}
    # y_i = sum_j H_ij u_j: every entry in parallel, input j fanned out, outputs summed per row.
    keys = sorted(entries)
    big = od.append(*[entries[k] for k in keys])
    fan = np.zeros((len(keys), n))
    gather = np.zeros((n, len(keys)))
    for col, (i, j) in enumerate(keys):
        fan[col, j] = 1.0
        gather[i, col] = 1.0
    g = od.SS(big.a, big.b @ fan, gather @ big.c, gather @ big.d @ fan)
    return _minimal(g)


def _first_order(num1, num0, den1, den0) -> od.SS:
    if den1 == 0.0:  # a static gain
        return od.SS(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[num0 / den0]]))
    return od.first_order(num1, num0, den1, den0)


def weights_of(w1, w2):
    return (od.append(*[_first_order(b1, b0, 1.0, a0) for b1, b0, a0 in w1]),
            od.append(*[_first_order(c1, 1.0, d1, 1.0) for c1, d1 in w2]))


def freqresp(sys: od.SS, w: float) -> np.ndarray:
    n = sys.a.shape[0]
    if n == 0:
        return sys.d.astype(complex)
    return sys.c @ np.linalg.solve(1j * w * np.eye(n) - sys.a, sys.b) + sys.d


@pytest.fixture(scope="module", params=RIGS)
def rig_design(request, marths_bin, repo_root, tmp_path_factory):
    name = request.param
    path = repo_root / "data" / "rigs" / f"{name}.toml"
    out = tmp_path_factory.mktemp(f"rig-{name}") / "design.json"
    proc = subprocess.run([str(marths_bin), "design", "--plant", str(path), "--json", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return name, tomllib.loads(path.read_text()), json.loads(out.read_text())


def test_rig_design_matches_an_independent_computation(rig_design):
    name, rig, rust = rig_design
    g = plant_of(rig)
    w1, w2 = weights_of(rust["weights"]["w1"], rust["weights"]["w2"])
    shaped = _minimal(od.series(od.series(w1, g), w2))
    gm = od.glover_mcfarlane(shaped, rust["gamma_factor"], balance=False)
    assert abs(gm["gamma_min"] - rust["gamma_min"]) <= 1e-4 * gm["gamma_min"], (name, gm["gamma_min"],
                                                                               rust["gamma_min"])
    # K = -(W1 Ks W2): u = K e; Ks in positive feedback on the shaped plant.
    k = od.negate(od.series(od.series(w2, gm["Ks"]), w1))
    for point in rust["controller_response"]:
        w = point["w_rad_s"]
        mine = freqresp(k, w)
        theirs = np.array(point["re"]) + 1j * np.array(point["im"])
        scale = np.max(np.abs(mine))
        assert np.max(np.abs(mine - theirs)) <= 1e-6 * scale, (name, w, mine, theirs)


def test_default_weights_follow_the_documented_rule(rig_design):
    """docs/rig-file.md: W1_i = b1 (s + w_c/4)/(s + 0.01), |W1_i G_ii|(j w_c) = 1, w_c = k times the -3 dB
    frequency of G_ii, k the largest 2^(j/4) <= 32 with gamma_min <= 2.5."""
    name, rig, rust = rig_design
    if rust["weights"]["from"] != "default rule":
        pytest.skip(f"{name} gives its weights")
    g = plant_of(rig)
    k = rust["weights"]["crossover_multiple"]
    j = round(4 * np.log2(k))
    assert abs(k - 2 ** (j / 4)) < 1e-12 and 0 <= j <= 20
    for i, (b1, b0, a0) in enumerate(rust["weights"]["w1"]):
        g0 = abs(freqresp(g, 0.0)[i, i])
        mag = lambda w: abs(freqresp(g, w)[i, i])  # noqa: E731
        lo, hi = 1e-3, 1e6
        for _ in range(200):
            mid = np.sqrt(lo * hi)
            lo, hi = (mid, hi) if mag(mid) > g0 / np.sqrt(2) else (lo, mid)
        wb = np.sqrt(lo * hi)
        wc = k * wb
        assert a0 == 0.01
        assert abs(b0 / b1 - wc / 4) <= 1e-6 * wc, (name, i)
        loop = abs((b1 * 1j * wc + b0) / (1j * wc + a0)) * mag(wc)
        assert abs(loop - 1.0) <= 1e-6, (name, i, loop)
    assert rust["gamma_min"] <= 2.5


def test_a_bad_rig_file_is_refused_naming_the_key_and_writes_nothing(marths_bin, repo_root, tmp_path):
    text = (repo_root / "data" / "rigs" / "three.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("zeros = []", "zeros = [-1.0, -2.0, -3.0, -4.0]", 1))
    out = tmp_path / "design.json"
    proc = subprocess.run([str(marths_bin), "design", "--plant", str(bad), "--json", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert f"{bad}: plant.entry[1]: not proper: 4 zeros and 3 poles" in proc.stderr, proc.stderr
    assert not out.exists()
