"""Tests of the RCHP design.

Part A  - the independent oracle (oracle_design.py) validated against textbook facts.
Part B  - the oracle against the paper's numbers (Xie et al. 2025, section 4)        [Check 1]
Part C  - the Rust CLI (`marths design --json PATH`) against the oracle               [Check 2]
Part D  - the comparison helpers can fail (sanity of the test machinery itself)

Parts A, B and D need no Rust binary.  Part C needs it and FAILS (does not skip) without it.
Every tolerance is a named constant below or stated in the assertion message.
"""
from __future__ import annotations

import json
import math
import subprocess

import control
import numpy as np
import pytest
import scipy.signal as sig

import oracle_design as od
REPO = __import__("pathlib").Path(__file__).resolve().parents[2]

# ----------------------------------------------------------------------------- tolerances
# Part A (oracle self-checks)
TOL_SP93_GAMMA_ABS = 0.005  # S&P Example 9.3: gamma_min = 2.34 (+-0.005)
TOL_REALISATION_REL = 1e-9  # same transfer function via two realisations / formulas
TOL_ORACLE_RICCATI = 1e-12  # relative Riccati residual of the oracle
# Part B (oracle vs paper)
TOL_PAPER_GAMMA_ABS = 0.0005  # gamma_min 2.0445, gamma 2.2489 (four decimals in the paper)
TOL_PAPER_REL = 0.03  # delays, settling times, steady states: 3 %
TOL_PAPER_ETA_ABS = 0.0005  # eta printed with 3 decimals
TOL_CL_DELAY_SPREAD = 0.02  # "nearly constant": (max - min)/mean of the closed-loop delay < 2 %
# Part C (Rust vs oracle)
TOL_GAMMA_REL = 1e-6
TOL_DELAY_REL = 1e-6
TOL_SETTLING_REL = 1e-3
TOL_ETA_REL = 1e-6
TOL_STEADY_STATE_REL = 1e-6
TOL_FREQRESP_REL = 1e-6  # max over w of ||H_rust - H_oracle||_2 / ||H_oracle||_2
TOL_RICCATI_RESIDUAL = 1e-10
TOL_TUSTIN_VS_CONT_REL = 0.01  # discrete K(exp(jw dt)) vs continuous K(jw), w <= 100 rad/s
TOL_DISCRETE_VS_SCIPY_REL = 1e-8  # Rust Tustin vs scipy cont2discrete(bilinear) of the Rust K
TOL_PE_CUBIC_REL = 1e-9  # exact extrapolation of polynomials of the extrapolation's order
TOL_PE_CLOSED_FORM_REL = 1e-12  # coefficients vs eq. 17 evaluated at the Rust eta
TOL_GRID_ABS = 1e-12  # delay grid entries (rad/s)

W_CONTROLLER = np.logspace(-1, 4, 50)  # rad/s, controller / plant frequency-response checks
W_TUSTIN = np.logspace(-1, 2, 50)  # rad/s, discrete vs continuous controller (<= 100 rad/s)
W_DISCRETE_FULL = np.logspace(-1, np.log10(0.95 * math.pi / od.DT), 60)  # up to 0.95 Nyquist

# ----------------------------------------------------------------------------- paper numbers
PAPER_GAMMA_MIN = 2.0445
PAPER_GAMMA = 2.2489
PAPER_CL_DELAY = [4.4e-3, 5.45e-3]
PAPER_OL_DELAY_MIN = [17.6e-3, 10.5e-3]
PAPER_OL_DELAY_MAX = [63.4e-3, 24.7e-3]
PAPER_SETTLING_CL = [0.00878, 0.0121]
PAPER_SETTLING_OL = [0.238, 0.135]
PAPER_STEADY_STATE = [0.864, 0.926]
PAPER_ETA = [4.506, 5.581]
SP93_GAMMA_MIN = 2.34


# ----------------------------------------------------------------------------- helpers
def max_rel_err(h_test: np.ndarray, h_ref: np.ndarray) -> float:
    """max over frequencies of ||H_test - H_ref||_2 / ||H_ref||_2 (matrix 2-norm)."""
    assert h_test.shape == h_ref.shape, (h_test.shape, h_ref.shape)
    return max(np.linalg.norm(a - b, 2) / np.linalg.norm(b, 2) for a, b in zip(h_test, h_ref))


def rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.abs(b)))


def sys_of(design_json: dict, key: str) -> od.SS:
    return od.ss_from_json(design_json[key])


def spectral_abscissa(a: np.ndarray) -> float:
    return float(np.max(np.linalg.eigvals(a).real))


def random_cubic_check(coeffs, eta, dt, seed, degree=3) -> float:
    """Relative error of extrapolating a random polynomial of `degree` (a cubic by default) with the
    coefficients (on d_i, d_{i-1}, ...)."""
    rng = np.random.default_rng(seed)
    poly = rng.normal(size=degree + 1)  # p(t) = sum poly[k] t^k, t in seconds scaled by 1/(10 dt)
    t_i = rng.uniform(0.5, 2.0)

    def p(t):
        u = t / (10 * dt)
        return sum(poly[k] * u**k for k in range(degree + 1))

    samples = np.array([p(t_i - k * dt) for k in range(len(coeffs))])
    exact = p(t_i + eta * dt)
    return abs(np.dot(coeffs, samples) - exact) / max(abs(exact), np.max(np.abs(samples)))


# =============================================================================
# Part A: the oracle against textbook facts (no Rust binary needed)
# =============================================================================
def test_oracle_skogestad_postlethwaite_example_9_3():
    gs = od.sp_example_9_3()
    x, z, res = od.gm_riccati(gs)
    gmin = od.gm_gamma_min(x, z)
    assert abs(gmin - SP93_GAMMA_MIN) <= TOL_SP93_GAMMA_ABS, f"S&P Ex. 9.3 gamma_min {gmin:.5f} vs 2.34 +-0.005"
    assert max(res.values()) < TOL_ORACLE_RICCATI, res
    # Hankel-norm route gives the same number
    assert abs(od.gamma_min_via_hankel(gs) - gmin) / gmin < TOL_REALISATION_REL


def test_oracle_plant_matches_zpk_and_python_control(constants, oracle):
    w = W_CONTROLLER
    h = od.freqresp(oracle["plant"], w)
    direct = od.plant_zpk_response(constants, w)
    assert max_rel_err(h, direct) < TOL_REALISATION_REL, "modal realisation vs direct zpk evaluation"
    # independent route: python-control zpk objects
    zpk = constants["plant_nominal_zpk"]
    frame = [complex(re, im) for re, im in zpk["frame_poles"]]
    h_ctrl = np.empty_like(h)
    for (i, j), name in {(0, 0): "H11", (0, 1): "H12", (1, 0): "H21", (1, 1): "H22"}.items():
        e = zpk[name]
        poles = [p for p in e["poles"] if not isinstance(p, str)] + frame
        tf = control.zpk(e["zeros"], poles, e["gain"])
        h_ctrl[:, i, j] = np.asarray(tf(1j * w)).ravel()
    assert max_rel_err(h, h_ctrl) < TOL_REALISATION_REL, "modal realisation vs python-control zpk"
    # the 8-state realisation shipped in benchmark_constants.json
    pss = constants["plant_nominal_ss"]
    h_json = od.freqresp(od.ss(pss["A"], pss["B"], pss["C"], pss["D"]), w)
    assert max_rel_err(h, h_json) < TOL_REALISATION_REL, "modal realisation vs plant_nominal_ss"
    dc = od.dcgain(oracle["plant"])
    assert rel(dc, zpk["dc_gain"]) < TOL_REALISATION_REL, (dc, zpk["dc_gain"])
    assert oracle["plant"].a.shape == (8, 8)


def test_oracle_shaped_plant_is_w2_g_w1_and_minimal(oracle):
    w = W_CONTROLLER
    prod = np.array([a @ b @ c for a, b, c in zip(od.freqresp(oracle["w2_ss"], w),
                                                  od.freqresp(oracle["plant"], w),
                                                  od.freqresp(oracle["w1_ss"], w))])
    for key in ("shaped_plant", "shaped_plant_balanced"):
        assert max_rel_err(od.freqresp(oracle[key], w), prod) < TOL_REALISATION_REL, key
    assert oracle["shaped_plant"].a.shape == (12, 12)
    hsv = oracle["hsv"]
    assert hsv.min() / hsv.max() > 1e-10, f"12-state shaped plant should be minimal, HSV {hsv}"


def test_oracle_riccati_solutions(oracle):
    gs, x, z = oracle["shaped_plant_balanced"], oracle["X"], oracle["Z"]
    res = od.riccati_relative_residual(gs, x, z)
    assert max(res.values()) < TOL_ORACLE_RICCATI, res
    for m in (x, z):
        assert np.allclose(m, m.T, rtol=0, atol=1e-12 * np.abs(m).max())
        assert np.linalg.eigvalsh(m).min() > -1e-10 * np.abs(m).max(), "X, Z must be PSD"
    assert spectral_abscissa(gs.a - gs.b @ gs.b.T @ x) < 0, "X must be stabilising"
    assert spectral_abscissa(gs.a - z @ gs.c.T @ gs.c) < 0, "Z must be stabilising"


def test_oracle_gamma_min_is_realisation_and_route_independent(oracle):
    x, z, res = od.gm_riccati(oracle["shaped_plant"])  # unbalanced, block-triangular realisation
    assert max(res.values()) < TOL_ORACLE_RICCATI, res
    g_unbal = od.gm_gamma_min(x, z)
    g_hankel = od.gamma_min_via_hankel(oracle["shaped_plant_balanced"])
    for g in (g_unbal, g_hankel):
        assert abs(g - oracle["gamma_min"]) / oracle["gamma_min"] < TOL_REALISATION_REL, (g, oracle["gamma_min"])


def test_oracle_normalised_coprime_factors(oracle):
    gs = oracle["shaped_plant_balanced"]
    n_t, m_t = od.normalized_lcf(gs, oracle["Z"])
    w = np.logspace(-3, 5, 200)
    nw, mw, gw = od.freqresp(n_t, w), od.freqresp(m_t, w), od.freqresp(gs, w)
    err_norm = max(np.linalg.norm(a @ a.conj().T + b @ b.conj().T - np.eye(2), 2) for a, b in zip(nw, mw))
    assert err_norm < 1e-9, f"N N* + M M* = I violated by {err_norm:.2e}"
    assert max_rel_err(np.array([np.linalg.solve(b, a) for a, b in zip(nw, mw)]), gw) < 1e-9, "Gs = M^-1 N"


def test_oracle_central_controller_achieves_gamma(oracle):
    gs, ks = oracle["shaped_plant_balanced"], oracle["Ks"]
    # positive feedback u = Ks y is internally stable
    a_cl = np.block([[gs.a + gs.b @ ks.d @ gs.c, gs.b @ ks.c], [ks.b @ gs.c, ks.a]])
    assert spectral_abscissa(a_cl) < 0
    norm = od.lcf_robustness_norm(gs, ks, np.logspace(-3, 5, 3000))
    # any stabilising controller has norm >= gamma_min; the central one at gamma has norm <= gamma
    assert oracle["gamma_min"] * (1 - 1e-6) <= norm <= oracle["gamma"] * (1 + 1e-9), (
        f"||[K;I](I-GK)^-1[I G]||_inf = {norm:.6f} not in [gamma_min, gamma] = "
        f"[{oracle['gamma_min']:.6f}, {oracle['gamma']:.6f}]")


def test_oracle_final_controller_loop(oracle):
    g, k, t = oracle["plant"], oracle["controller"], oracle["closed_loop"]
    assert spectral_abscissa(t.a) < 0, "closed loop u = K (r - y) must be stable"
    w = W_CONTROLLER
    gw, kw = od.freqresp(g, w), od.freqresp(k, w)
    t_direct = np.array([np.linalg.solve(np.eye(2) + a @ b, a @ b) for a, b in zip(gw, kw)])
    assert max_rel_err(od.freqresp(t, w), t_direct) < TOL_REALISATION_REL, "T = (I + G K)^-1 G K"
    assert np.linalg.norm(od.dcgain(t) - np.eye(2), 2) < 1e-3, "near-integral action: T(0) ~ I"
    # K = -(W1 Ks W2)
    k_direct = np.array([-(a @ b @ c) for a, b, c in zip(od.freqresp(oracle["w1_ss"], w),
                                                      od.freqresp(oracle["Ks"], w),
                                                      od.freqresp(oracle["w2_ss"], w))])
    assert max_rel_err(kw, k_direct) < TOL_REALISATION_REL


def test_oracle_settling_is_grid_independent(oracle):
    """The refined settling time equals the last grid crossing on a 1e-5 s grid (to one grid step)."""
    for sys, key, horizon in ((oracle["closed_loop"], "controlled", 0.5), (oracle["plant"], "open_loop", 2.0)):
        for i in range(2):
            coarse = od.settling_time(sys, i, i, horizon, h=1e-5, refine=False)
            exact = oracle["settling_time_2pct_s"][key][i]
            assert coarse <= exact <= coarse + 1e-5 + 1e-12, (key, i, coarse, exact)
            # scipy.signal.step on a dense grid agrees
            t = np.linspace(0.0, horizon, int(round(horizon / 1e-5)) + 1)
            _, y = sig.step((sys.a, sys.b[:, [i]], sys.c[[i]], sys.d[[i]][:, [i]]), T=t)
            yf = od.dcgain(sys)[i, i]
            k = np.nonzero(np.abs(y - yf) > od.SETTLING_FRACTION * abs(yf))[0][-1]
            assert t[k] <= exact <= t[k + 1] + 1e-12, ("scipy.signal.step", key, i, t[k], exact)


def test_oracle_pe_coefficients_are_lagrange():
    for eta in (0.0, 1.0, 4.506, 5.581, 7.3):
        a, b = od.pe_coefficients(eta), od.lagrange_extrapolation_coefficients(eta)
        assert np.allclose(a, b, rtol=1e-13, atol=1e-12), (eta, a, b)
        assert abs(a.sum() - 1.0) < 1e-12, "extrapolation reproduces constants"
    assert np.allclose(od.pe_coefficients(0.0), [1, 0, 0, 0])


# =============================================================================
# Part B: the oracle against the paper [Check 1]
# =============================================================================
def test_paper_gamma(oracle):
    assert abs(oracle["gamma_min"] - PAPER_GAMMA_MIN) <= TOL_PAPER_GAMMA_ABS, f"gamma_min {oracle['gamma_min']:.6f}"
    assert abs(oracle["gamma"] - PAPER_GAMMA) <= TOL_PAPER_GAMMA_ABS, f"gamma {oracle['gamma']:.6f}"
    assert abs(oracle["gamma"] - od.GAMMA_FACTOR * oracle["gamma_min"]) < 1e-12


@pytest.mark.parametrize("i", [0, 1])
def test_paper_closed_loop_delay(oracle, i):
    d = oracle["closed_loop_delay_s"]
    assert rel(d["mean"][i], PAPER_CL_DELAY[i]) < TOL_PAPER_REL, f"mean delay {d['mean'][i] * 1e3:.4f} ms (3 %)"
    spread = (d["max"][i] - d["min"][i]) / d["mean"][i]
    assert spread < TOL_CL_DELAY_SPREAD, f"closed-loop delay not nearly constant: spread {spread:.2%}"


def test_paper_delay_definition_is_linear_grid_mean(oracle):
    """The paper prints 4.4 ms and 5.45 ms.  The mean over the linear grid (4.4485, 5.4462 ms) rounds to
    both (2 and 3 significant digits); the low-frequency limit (5.4392 ms) and the 100 rad/s value
    (5.4724 ms) of actuator 2 do not round to 5.45 ms, nor does the log-grid mean (5.4438 ms)."""
    mean = np.array(oracle["closed_loop_delay_s"]["mean"]) * 1e3
    assert round(mean[0], 1) == 4.4 and round(mean[1], 2) == 5.45, mean
    curve2 = oracle["closed_loop_delay_curves"][1] * 1e3
    assert round(curve2[0], 2) != 5.45 and round(curve2[-1], 2) != 5.45, (curve2[0], curve2[-1])


@pytest.mark.parametrize("i", [0, 1])
def test_paper_open_loop_delay_range(oracle, i):
    d = oracle["open_loop_delay_s"]
    assert rel(d["min"][i], PAPER_OL_DELAY_MIN[i]) < TOL_PAPER_REL, f"min {d['min'][i] * 1e3:.3f} ms (3 %)"
    assert rel(d["max"][i], PAPER_OL_DELAY_MAX[i]) < TOL_PAPER_REL, f"max {d['max'][i] * 1e3:.3f} ms (3 %)"


@pytest.mark.parametrize("i", [0, 1])
def test_paper_settling_times(oracle, i):
    st = oracle["settling_time_2pct_s"]
    assert rel(st["controlled"][i], PAPER_SETTLING_CL[i]) < TOL_PAPER_REL, f"controlled {st['controlled'][i]:.6f} s"
    assert rel(st["open_loop"][i], PAPER_SETTLING_OL[i]) < TOL_PAPER_REL, f"open loop {st['open_loop'][i]:.6f} s"


def test_paper_settling_needs_fine_time_grid(oracle):
    """Documents a finding: sampled at dt = 1/1024 s the controlled settling time of actuator 1 is
    0.0078 s (11 % off the paper's 0.00878 s); the fine-grid / exact value reproduces the paper."""
    coarse = od.settling_time(oracle["closed_loop"], 0, 0, 0.5, h=od.DT, refine=False)
    assert rel(coarse, PAPER_SETTLING_CL[0]) > TOL_PAPER_REL
    assert rel(oracle["settling_time_2pct_s"]["controlled"][0], PAPER_SETTLING_CL[0]) < 0.001


def test_paper_open_loop_steady_state(oracle):
    assert rel(oracle["open_loop_steady_state"], PAPER_STEADY_STATE) < TOL_PAPER_REL, oracle["open_loop_steady_state"]


def test_paper_eta(oracle):
    eta_paper_tau = np.array(PAPER_CL_DELAY) / od.DT
    assert np.all(np.abs(eta_paper_tau - PAPER_ETA) <= TOL_PAPER_ETA_ABS), f"tau_paper/dt = {eta_paper_tau}"
    assert rel(oracle["eta"], PAPER_ETA) < TOL_PAPER_REL, f"oracle eta {oracle['eta']} (3 %)"
    c = od.pe_coefficients(PAPER_ETA[0])
    assert np.allclose(c, [45, -110, 93, -27], atol=0.5), f"docs/benchmark.md: about 45, -110, 93, -27; got {c}"


# =============================================================================
# Part C: the Rust CLI against the oracle [Check 2]  (needs target/release/marths)
# =============================================================================
SCHEMA_KEYS = ["dt", "w1", "w2", "gamma_factor", "gamma_min", "gamma", "riccati_relative_residual", "plant",
               "shaped_plant", "controller", "controller_discrete", "delay_band_rad_s", "delay_grid_rad_s",
               "closed_loop_delay_s", "open_loop_delay_s", "settling_time_2pct_s", "open_loop_steady_state",
               "eta", "pe_order", "pe_window", "pe_coefficients", "outer_loop_margins"]


def test_rust_schema(rust_design):
    missing = [k for k in SCHEMA_KEYS if k not in rust_design]
    assert not missing, f"missing keys {missing}"
    for key in ("plant", "shaped_plant", "controller", "controller_discrete"):
        s = sys_of(rust_design, key)
        assert s.b.shape[1] == 2 and s.c.shape[0] == 2, f"{key} must be 2x2 (got {s.d.shape})"
        assert np.all(np.isfinite(s.a)) and np.all(np.isfinite(s.b)) and np.all(np.isfinite(s.c))
    for key in ("closed_loop_delay_s", "open_loop_delay_s"):
        assert set(rust_design[key]) >= {"mean", "min", "max"}, key
        assert all(len(rust_design[key][s]) == 2 for s in ("mean", "min", "max")), key
    assert set(rust_design["settling_time_2pct_s"]) >= {"controlled", "open_loop"}
    assert set(rust_design["riccati_relative_residual"]) >= {"x", "z"}
    assert np.array(rust_design["pe_coefficients"], dtype=float).shape == (2, rust_design["pe_window"])
    assert len(rust_design["eta"]) == 2 and len(rust_design["open_loop_steady_state"]) == 2


def test_rust_fixed_parameters(rust_design):
    assert rust_design["dt"] == od.DT
    assert np.allclose(rust_design["w1"], od.W1_PAPER, rtol=1e-15, atol=0), rust_design["w1"]
    assert np.allclose(rust_design["w2"], od.W2_PAPER, rtol=1e-15, atol=0), rust_design["w2"]
    assert rust_design["gamma_factor"] == od.GAMMA_FACTOR
    assert rust_design["delay_band_rad_s"] == od.DELAY_BAND
    grid = np.asarray(rust_design["delay_grid_rad_s"], dtype=float)
    assert grid.shape == od.DELAY_GRID.shape, grid.shape
    assert np.max(np.abs(grid - od.DELAY_GRID)) < TOL_GRID_ABS, "grid must be 100 k/1000, k = 1..1000"
    cd = rust_design["controller_discrete"]
    assert cd["dt"] == od.DT and cd["method"] == "tustin", (cd.get("dt"), cd.get("method"))


def test_rust_gamma(rust_design, oracle):
    for key in ("gamma_min", "gamma"):
        assert rel(rust_design[key], oracle[key]) < TOL_GAMMA_REL, (
            f"{key}: rust {rust_design[key]!r} vs oracle {oracle[key]!r} (rel {TOL_GAMMA_REL})")
    assert abs(rust_design["gamma"] - rust_design["gamma_factor"] * rust_design["gamma_min"]) <= 1e-12 * rust_design["gamma"]


def test_rust_riccati_residuals(rust_design):
    res = rust_design["riccati_relative_residual"]
    for key in ("x", "z"):
        assert 0 <= res[key] < TOL_RICCATI_RESIDUAL, f"Riccati {key} residual {res[key]} >= {TOL_RICCATI_RESIDUAL}"


def test_rust_plant_frequency_response(rust_design, oracle, constants):
    w = W_CONTROLLER
    h = od.freqresp(sys_of(rust_design, "plant"), w)
    assert max_rel_err(h, od.freqresp(oracle["plant"], w)) < TOL_FREQRESP_REL
    assert max_rel_err(h, od.plant_zpk_response(constants, w)) < TOL_FREQRESP_REL
    assert not np.any(sys_of(rust_design, "plant").d), "plant must be strictly proper"


def test_rust_shaped_plant_frequency_response(rust_design, oracle):
    gs = sys_of(rust_design, "shaped_plant")
    assert gs.a.shape == (12, 12), f"shaped plant should have 12 states, has {gs.a.shape[0]}"
    assert not np.any(gs.d), "shaped plant must be strictly proper"
    w = W_CONTROLLER
    assert max_rel_err(od.freqresp(gs, w), od.freqresp(oracle["shaped_plant"], w)) < TOL_FREQRESP_REL


def test_rust_shaped_plant_gives_rust_gamma_min(rust_design):
    """Consistency: the oracle's Riccati solution on the Rust shaped plant (balanced first) gives the
    Rust gamma_min (rel 1e-6)."""
    gs = sys_of(rust_design, "shaped_plant")
    assert spectral_abscissa(gs.a) < 0
    gs_b, _ = od.balanced(gs)
    x, z, res = od.gm_riccati(gs_b)
    assert max(res.values()) < TOL_RICCATI_RESIDUAL, res
    assert rel(od.gm_gamma_min(x, z), rust_design["gamma_min"]) < TOL_GAMMA_REL


def test_rust_controller_frequency_response(rust_design, oracle):
    w = W_CONTROLLER
    err = max_rel_err(od.freqresp(sys_of(rust_design, "controller"), w), od.freqresp(oracle["controller"], w))
    assert err < TOL_FREQRESP_REL, f"K(jw) rust vs oracle: max rel err {err:.3e} >= {TOL_FREQRESP_REL}"


def test_rust_continuous_closed_loop(rust_design, oracle):
    t_rust = od.feedback_negative(sys_of(rust_design, "plant"), sys_of(rust_design, "controller"))
    assert spectral_abscissa(t_rust.a) < 0, "continuous closed loop must be stable"
    w = W_CONTROLLER
    assert max_rel_err(od.freqresp(t_rust, w), od.freqresp(oracle["closed_loop"], w)) < TOL_FREQRESP_REL


@pytest.mark.parametrize("loop", ["closed_loop_delay_s", "open_loop_delay_s"])
@pytest.mark.parametrize("stat", ["mean", "min", "max"])
def test_rust_delays(rust_design, oracle, loop, stat):
    r, o = rust_design[loop][stat], oracle[loop][stat]
    assert rel(r, o) < TOL_DELAY_REL, f"{loop}.{stat}: rust {r} vs oracle {o} (rel {TOL_DELAY_REL})"


@pytest.mark.parametrize("kind", ["controlled", "open_loop"])
def test_rust_settling(rust_design, oracle, kind):
    r, o = rust_design["settling_time_2pct_s"][kind], oracle["settling_time_2pct_s"][kind]
    assert rel(r, o) < TOL_SETTLING_REL, f"settling {kind}: rust {r} vs oracle {o} (rel {TOL_SETTLING_REL})"


def test_rust_open_loop_steady_state(rust_design, oracle):
    r, o = rust_design["open_loop_steady_state"], oracle["open_loop_steady_state"]
    assert rel(r, o) < TOL_STEADY_STATE_REL, (r, o)


def test_rust_eta(rust_design, oracle):
    eta = np.asarray(rust_design["eta"], dtype=float)
    assert rel(eta, oracle["eta"]) < TOL_ETA_REL, f"eta rust {eta} vs oracle {oracle['eta']} (rel {TOL_ETA_REL})"
    own = np.asarray(rust_design["closed_loop_delay_s"]["mean"]) / rust_design["dt"]
    assert rel(eta, own) < 1e-12, "eta must be the closed-loop mean delay / dt"


def test_rust_pe_coefficients_closed_form(rust_design, oracle):
    """The default design fits a quadratic to the last pe_window = 12 samples by least squares (numpy.polyfit
    oracle); its coefficients still reproduce constants exactly."""
    coeffs = np.asarray(rust_design["pe_coefficients"], dtype=float)
    window, order = rust_design["pe_window"], rust_design["pe_order"]
    assert (order, window) == (2, 12) and coeffs.shape == (2, window)
    for i, eta in enumerate(rust_design["eta"]):
        assert rel(coeffs[i], od.least_squares_pe_coefficients(eta, window, order)) < 1e-9, (i, coeffs[i])
        assert abs(coeffs[i].sum() - 1.0) < 1e-12
    from_oracle_eta = np.array([od.least_squares_pe_coefficients(e, window, order) for e in oracle["eta"]])
    assert rel(coeffs, from_oracle_eta) < 1e-5, "coefficients vs oracle (follows from eta, rel 1e-5)"


def test_rust_lagrange_window_is_the_papers_eq_17(marths_bin, tmp_path):
    """`marths design --pe-order 3 --pe-window 0`: the paper's Lagrange cubic, eq. 17 in closed form."""
    out = tmp_path / "design.json"
    subprocess.run([str(marths_bin), "design", "--pe-order", "3", "--pe-window", "0", "--json", str(out)],
                   check=True, capture_output=True, cwd=REPO)
    d = json.loads(out.read_text())
    coeffs = np.asarray(d["pe_coefficients"], dtype=float)
    for i, eta in enumerate(d["eta"]):
        assert rel(coeffs[i], od.pe_coefficients(eta)) < TOL_PE_CLOSED_FORM_REL, (i, coeffs[i])


def test_rust_outer_loop_margins(rust_design):
    """`marths design` analyses the outer loop for both couplings: every variant stable, the paper's Lagrange
    extrapolation's critical crossing under Jacobi where its runs chatter (413 Hz)."""
    rows = {(m["controller"], m["coupling"]): m for m in rust_design["outer_loop_margins"]}
    assert len(rows) == 6, rows.keys()
    assert all(m["closed_loop_decays"] and m["gain_margin"] > 1.0 for m in rows.values())
    lagrange = rows[("RCHP, paper's Lagrange cubic", "Jacobi (one step)")]
    assert 380 <= lagrange["gain_margin_hz"] <= 450, lagrange
    default = rows[("RCHP, pe_order = 2, pe_window = 12", "Jacobi (one step)")]
    assert default["gain_margin"] >= lagrange["gain_margin"], (default, lagrange)


@pytest.mark.parametrize("seed", range(5))
def test_rust_pe_coefficients_reproduce_polynomials_of_their_order(rust_design, seed):
    coeffs = np.asarray(rust_design["pe_coefficients"], dtype=float)
    order = rust_design["pe_order"]
    for i, eta in enumerate(rust_design["eta"]):
        err = random_cubic_check(coeffs[i], eta, rust_design["dt"], seed, degree=order)
        assert err < TOL_PE_CUBIC_REL, f"actuator {i + 1}: order-{order} extrapolation rel err {err:.2e}"
        # one degree more is not exact (the check can fail)
        assert random_cubic_check(coeffs[i], eta, rust_design["dt"], seed, degree=order + 1) > 10 * TOL_PE_CUBIC_REL


def test_rust_discrete_controller_vs_continuous(rust_design):
    kd = sys_of(rust_design, "controller_discrete")
    kc = sys_of(rust_design, "controller")
    err = max_rel_err(od.freqresp(kd, W_TUSTIN, discrete_dt=od.DT), od.freqresp(kc, W_TUSTIN))
    assert err < TOL_TUSTIN_VS_CONT_REL, f"Kd(exp(jw dt)) vs K(jw), w <= 100 rad/s: {err:.3e}"


def test_rust_discrete_controller_vs_scipy_bilinear(rust_design):
    kd = sys_of(rust_design, "controller_discrete")
    kc = sys_of(rust_design, "controller")
    a, b, c, d, _ = sig.cont2discrete((kc.a, kc.b, kc.c, kc.d), od.DT, method="bilinear")
    ref = od.SS(a, b, c, d)
    err = max_rel_err(od.freqresp(kd, W_DISCRETE_FULL, discrete_dt=od.DT),
                      od.freqresp(ref, W_DISCRETE_FULL, discrete_dt=od.DT))
    assert err < TOL_DISCRETE_VS_SCIPY_REL, f"Rust Tustin vs scipy bilinear: {err:.3e} >= {TOL_DISCRETE_VS_SCIPY_REL}"


def test_rust_discrete_closed_loop_stable(rust_design, oracle):
    """Rust discrete controller with the ZOH-discretised (oracle) nominal plant: spectral radius < 1."""
    g = oracle["plant"]
    ad, bd, cd, dd, _ = sig.cont2discrete((g.a, g.b, g.c, g.d), od.DT, method="zoh")
    assert not np.any(dd)
    k = sys_of(rust_design, "controller_discrete")
    a_cl = np.block([[ad - bd @ k.d @ cd, bd @ k.c], [-k.b @ cd, k.a]])
    rho = float(np.max(np.abs(np.linalg.eigvals(a_cl))))
    assert rho < 1.0, f"discrete closed loop spectral radius {rho}"


# =============================================================================
# Part D: the checks above can fail
# =============================================================================
def test_freqresp_check_detects_perturbed_controller(oracle):
    k = oracle["controller"]
    bad = od.SS(k.a, k.b, k.c * (1 + 1e-5), k.d)
    assert max_rel_err(od.freqresp(bad, W_CONTROLLER), od.freqresp(k, W_CONTROLLER)) > TOL_FREQRESP_REL
    shifted = od.SS(k.a - 1e-4 * np.eye(k.a.shape[0]), k.b, k.c, k.d)
    assert max_rel_err(od.freqresp(shifted, W_CONTROLLER), od.freqresp(k, W_CONTROLLER)) > TOL_FREQRESP_REL


def test_pe_check_detects_wrong_coefficients():
    eta = 4.5
    good = od.pe_coefficients(eta)
    assert random_cubic_check(good, eta, od.DT, 0) < TOL_PE_CUBIC_REL
    assert random_cubic_check(good * (1 + 1e-6), eta, od.DT, 0) > TOL_PE_CUBIC_REL
    assert random_cubic_check(od.pe_coefficients(eta + 1e-6), eta, od.DT, 0) > TOL_PE_CUBIC_REL


def test_tustin_check_detects_wrong_discretisation(oracle):
    k = oracle["controller"]
    a, b, c, d, _ = sig.cont2discrete((k.a, k.b, k.c, k.d), od.DT, method="bilinear")
    tustin = od.SS(a, b, c, d)
    a2, b2, c2, d2, _ = sig.cont2discrete((k.a, k.b, k.c, k.d), od.DT, method="zoh")
    zoh = od.SS(a2, b2, c2, d2)
    ref = od.freqresp(tustin, W_DISCRETE_FULL, discrete_dt=od.DT)
    assert max_rel_err(od.freqresp(zoh, W_DISCRETE_FULL, discrete_dt=od.DT), ref) > TOL_DISCRETE_VS_SCIPY_REL
    # Tustin at twice the sample time is a different controller too
    a3, b3, c3, d3, _ = sig.cont2discrete((k.a, k.b, k.c, k.d), 2 * od.DT, method="bilinear")
    assert max_rel_err(od.freqresp(od.SS(a3, b3, c3, d3), W_TUSTIN, discrete_dt=od.DT),
                       od.freqresp(k, W_TUSTIN)) > TOL_TUSTIN_VS_CONT_REL
