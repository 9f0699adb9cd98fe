"""Independent Python reference ("oracle") for the RCHP controller design.

RCHP = Glover-McFarlane H-infinity loop shaping + 3rd-order polynomial extrapolation
(Xie et al. 2025, sections 3-4), applied to the nominal control plant of the multi-axial
RTHS benchmark (Condori Uribe et al. 2023).

Written from the textbook formulas only (McFarlane & Glover 1990; Skogestad & Postlethwaite,
"Multivariable Feedback Control", 2nd ed. 2005, section 9.4.1), with numpy / scipy
(python-control is used only as an independent cross-check in the tests).  It does not use
or mirror the Rust implementation.

Conventions
-----------
* State spaces are plain ``SS(a, b, c, d)`` named tuples of 2-D numpy arrays.
* ``Ks`` is the central Glover-McFarlane controller for the *shaped* plant in the
  positive-feedback textbook form ``u_s = Ks y_s``.
* The final controller is ``K = -(W1 Ks W2)`` for the negative-feedback loop ``u = K (r - y)``.
* ``T = (I + G K)^-1 G K`` is the closed loop from r to y.

Realisation choices (numerical conditioning matters, see docs/benchmark.md "Discretisation and
numerical conditioning"):
* every SISO entry of the plant is realised in *real modal form* from its zeros/poles/gain
  (partial fractions), one modal block per plant column (H11/H21 share poles, H12/H22 share
  poles) -> 8 states;
* the shaped plant is the series connection W1 -> G -> W2 (block-triangular, 12 states),
  then transformed to a balanced realisation (square-root method) before the Riccati equations
  are solved.  ``riccati_relative_residual`` reports the relative residuals.
"""
from __future__ import annotations

import json
from collections import namedtuple
from pathlib import Path

import numpy as np
import scipy.linalg as sla

SS = namedtuple("SS", "a b c d")

DT = 1.0 / 1024.0
W1_PAPER = [[22.5, 520.0, 0.01], [2.8, 400.0, 0.01]]  # (b1 s + b0)/(s + a0)
W2_PAPER = [[0.057, 0.04], [0.0425, 0.028]]  # (c1 s + 1)/(d1 s + 1)
GAMMA_FACTOR = 1.1
DELAY_BAND = 100.0
DELAY_GRID = DELAY_BAND * np.arange(1, 1001) / 1000.0
SETTLING_FRACTION = 0.02

REPO = Path(__file__).resolve().parents[2]
CONSTANTS_PATH = REPO / "data" / "benchmark_constants.json"


# --------------------------------------------------------------------------- state-space basics
def ss(a, b, c, d) -> SS:
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float).reshape(a.shape[0], -1)
    c = np.asarray(c, dtype=float).reshape(-1, a.shape[0])
    d = np.asarray(d, dtype=float).reshape(c.shape[0], b.shape[1])
    return SS(a, b, c, d)


def ss_from_json(obj) -> SS:
    """State space from the JSON convention (keys a, b, c, d; matrices as lists of rows)."""
    a = np.array(obj["a"], dtype=float)
    n = a.shape[0] if a.size else 0
    a = a.reshape(n, n)
    d = np.atleast_2d(np.array(obj["d"], dtype=float))
    p, m = d.shape
    b = np.array(obj["b"], dtype=float).reshape(n, m)
    c = np.array(obj["c"], dtype=float).reshape(p, n)
    return SS(a, b, c, d)


def series(first: SS, second: SS) -> SS:
    """y = second(first(u))."""
    n1, n2 = first.a.shape[0], second.a.shape[0]
    a = np.block([[first.a, np.zeros((n1, n2))], [second.b @ first.c, second.a]])
    b = np.vstack([first.b, second.b @ first.d])
    c = np.hstack([second.d @ first.c, second.c])
    d = second.d @ first.d
    return SS(a, b, c, d)


def append(*systems: SS) -> SS:
    """Block-diagonal (parallel, separate inputs and outputs) connection."""
    a = sla.block_diag(*[s.a for s in systems])
    b = sla.block_diag(*[s.b for s in systems])
    c = sla.block_diag(*[s.c for s in systems])
    d = sla.block_diag(*[s.d for s in systems])
    return SS(a, b, c, d)


def negate(sys: SS) -> SS:
    return SS(sys.a, sys.b, -sys.c, -sys.d)


def transform(sys: SS, t: np.ndarray, tinv: np.ndarray) -> SS:
    """New state x_new = t x."""
    return SS(t @ sys.a @ tinv, t @ sys.b, sys.c @ tinv, sys.d)


def freqresp(sys: SS, w, discrete_dt: float | None = None) -> np.ndarray:
    """Frequency response H(s) at s = j w (continuous) or z = exp(j w dt) (discrete).

    Returns an array of shape (len(w), p, m)."""
    w = np.atleast_1d(np.asarray(w, dtype=float))
    n = sys.a.shape[0]
    out = np.empty((w.size, sys.c.shape[0], sys.b.shape[1]), dtype=complex)
    eye = np.eye(n)
    for k, wk in enumerate(w):
        s = np.exp(1j * wk * discrete_dt) if discrete_dt else 1j * wk
        out[k] = sys.c @ np.linalg.solve(s * eye - sys.a, sys.b) + sys.d
    return out


def dcgain(sys: SS) -> np.ndarray:
    return sys.d - sys.c @ np.linalg.solve(sys.a, sys.b)


def feedback_negative(g: SS, k: SS) -> SS:
    """Closed loop r -> y for u = K (r - y), y = G u (G strictly proper not required if D_G D_K = 0)."""
    if np.any(g.d):
        raise ValueError("feedback_negative assumes a strictly proper plant")
    a = np.block([[g.a - g.b @ k.d @ g.c, g.b @ k.c], [-k.b @ g.c, k.a]])
    b = np.vstack([g.b @ k.d, k.b])
    c = np.hstack([g.c, np.zeros((g.c.shape[0], k.a.shape[0]))])
    d = np.zeros((g.c.shape[0], k.b.shape[1]))
    return SS(a, b, c, d)


def balanced(sys: SS) -> tuple[SS, np.ndarray]:
    """Balanced realisation of a stable system (square-root method).

    Returns the balanced system and the Hankel singular values."""
    wc = sla.solve_continuous_lyapunov(sys.a, -sys.b @ sys.b.T)
    wo = sla.solve_continuous_lyapunov(sys.a.T, -sys.c.T @ sys.c)
    wc = 0.5 * (wc + wc.T)
    wo = 0.5 * (wo + wo.T)
    lc = sla.cholesky(wc, lower=True)
    lo = sla.cholesky(wo, lower=True)
    u, hsv, vt = sla.svd(lo.T @ lc)
    s_half = np.sqrt(hsv)
    t = (u / s_half).T @ lo.T  # Sigma^-1/2 U' Lo'
    tinv = lc @ vt.T / s_half  # Lc V Sigma^-1/2
    return transform(sys, t, tinv), hsv


# --------------------------------------------------------------------------- plant
def _resolve_poles(entry, zpk):
    poles = []
    for p in entry["poles"]:
        if isinstance(p, str):
            poles.extend(complex(re, im) for re, im in zpk[p])
        else:
            poles.append(complex(p))
    return np.array(poles)


def column_modal(zeros_per_output, gains, poles) -> SS:
    """One-input, several-output real modal realisation of  g_i prod(s - z_i) / prod(s - p).

    All outputs share the (distinct) poles; each output is strictly proper."""
    poles = np.asarray(poles, dtype=complex)
    resid = []
    for zeros, gain in zip(zeros_per_output, gains):
        r = []
        for k, pk in enumerate(poles):
            others = np.delete(poles, k)
            r.append(gain * np.prod(pk - np.asarray(zeros, dtype=complex)) / np.prod(pk - others))
        resid.append(np.array(r))
    resid = np.array(resid)  # (outputs, poles)
    blocks_a, blocks_b, cols_c = [], [], []
    used = np.zeros(poles.size, dtype=bool)
    for k, pk in enumerate(poles):
        if used[k]:
            continue
        if abs(pk.imag) < 1e-12 * max(1.0, abs(pk)):
            blocks_a.append(np.array([[pk.real]]))
            blocks_b.append(np.array([[1.0]]))
            cols_c.append(resid[:, k].real.reshape(-1, 1))
            used[k] = True
        else:
            # conjugate partner
            j = int(np.argmin(np.abs(poles - np.conj(pk)) + used * 1e300 + (np.arange(poles.size) == k) * 1e300))
            used[k] = used[j] = True
            if pk.imag < 0:  # use the upper-half-plane member
                pk, k = poles[j], j
            sig, om = pk.real, pk.imag
            # z' = p z + u ; r z + conj(r z) = 2 Re(r) Re z - 2 Im(r) Im z
            blocks_a.append(np.array([[sig, -om], [om, sig]]))
            blocks_b.append(np.array([[1.0], [0.0]]))
            rk = resid[:, k]
            cols_c.append(np.column_stack([2 * rk.real, -2 * rk.imag]))
    a = sla.block_diag(*blocks_a)
    b = np.vstack(blocks_b)
    c = np.hstack(cols_c)
    return SS(a, b, c, np.zeros((c.shape[0], 1)))


def load_constants(path: Path = CONSTANTS_PATH) -> dict:
    with open(path) as f:
        return json.load(f)


def nominal_plant(constants: dict | None = None) -> SS:
    """8-state real modal realisation of H = [H11 H12; H21 H22] (command mm -> measured mm)."""
    zpk = (constants or load_constants())["plant_nominal_zpk"]
    col1 = column_modal([zpk["H11"]["zeros"], zpk["H21"]["zeros"]],
                        [zpk["H11"]["gain"], zpk["H21"]["gain"]],
                        _resolve_poles(zpk["H11"], zpk))
    col2 = column_modal([zpk["H12"]["zeros"], zpk["H22"]["zeros"]],
                        [zpk["H12"]["gain"], zpk["H22"]["gain"]],
                        _resolve_poles(zpk["H12"], zpk))
    # sanity: column-mates really share poles
    assert np.allclose(np.sort_complex(_resolve_poles(zpk["H11"], zpk)), np.sort_complex(_resolve_poles(zpk["H21"], zpk)))
    assert np.allclose(np.sort_complex(_resolve_poles(zpk["H12"], zpk)), np.sort_complex(_resolve_poles(zpk["H22"], zpk)))
    a = sla.block_diag(col1.a, col2.a)
    b = sla.block_diag(col1.b, col2.b)
    c = np.hstack([col1.c, col2.c])
    return SS(a, b, c, np.zeros((2, 2)))


def plant_zpk_response(constants: dict, w) -> np.ndarray:
    """Direct evaluation of the zpk entries at s = j w (no realisation), shape (len(w), 2, 2)."""
    zpk = constants["plant_nominal_zpk"]
    s = 1j * np.atleast_1d(np.asarray(w, dtype=float))
    out = np.empty((s.size, 2, 2), dtype=complex)
    for (i, j), name in {(0, 0): "H11", (0, 1): "H12", (1, 0): "H21", (1, 1): "H22"}.items():
        e = zpk[name]
        num = e["gain"] * np.prod([s - z for z in e["zeros"]], axis=0)
        den = np.prod([s - p for p in _resolve_poles(e, zpk)], axis=0)
        out[:, i, j] = num / den
    return out


# --------------------------------------------------------------------------- weights
def first_order(num1, num0, den1, den0) -> SS:
    """(num1 s + num0) / (den1 s + den0), den1 != 0."""
    a0 = den0 / den1
    d = num1 / den1
    b0 = num0 / den1 - d * a0  # residual numerator: (num0/den1 - d a0) / (s + a0)
    return ss([[-a0]], [[1.0]], [[b0]], [[d]])


def w1_ss(w1=W1_PAPER) -> SS:
    return append(*[first_order(b1, b0, 1.0, a0) for b1, b0, a0 in w1])


def w2_ss(w2=W2_PAPER) -> SS:
    return append(*[first_order(c1, 1.0, d1, 1.0) for c1, d1 in w2])


# --------------------------------------------------------------------------- Glover-McFarlane
def _gm_coefficients(sys: SS):
    """S = I + D'D, R = I + DD', Ar = A - B S^-1 D'C, Qx = C' R^-1 C and Qz = B S^-1 B' of the GM Riccati
    equations of `sys` (see gm_riccati)."""
    a, b, c, d = sys
    m, p = b.shape[1], c.shape[0]
    s_mat = np.eye(m) + d.T @ d
    r_mat = np.eye(p) + d @ d.T
    ar = a - b @ np.linalg.solve(s_mat, d.T @ c)
    qx = c.T @ np.linalg.solve(r_mat, c)
    qz = b @ np.linalg.solve(s_mat, b.T)
    return s_mat, r_mat, ar, qx, qz


def gm_riccati(sys: SS):
    """X and Z of the normalised-coprime-factor problem (general D; paper eqs. 10-11), and their relative
    residuals (riccati_relative_residual).

    X: (A - B S^-1 D'C)' X + X (A - B S^-1 D'C) - X B S^-1 B' X + C' R^-1 C = 0
    Z: (A - B S^-1 D'C) Z + Z (A - B S^-1 D'C)' - Z C' R^-1 C Z + B S^-1 B' = 0
    with S = I + D'D, R = I + DD'.  scipy: a'X + Xa - X b r^-1 b' X + q = 0."""
    _, b, c, _ = sys
    s_mat, r_mat, ar, qx, qz = _gm_coefficients(sys)
    x = sla.solve_continuous_are(ar, b, qx, s_mat)
    z = sla.solve_continuous_are(ar.T, c.T, qz, r_mat)
    x = 0.5 * (x + x.T)
    z = 0.5 * (z + z.T)
    return x, z, riccati_relative_residual(sys, x, z)


def riccati_relative_residual(sys: SS, x: np.ndarray, z: np.ndarray) -> dict:
    """Relative residuals of given X, Z for the (D = 0 or general) GM Riccati equations:
    ||res||_F / (sum of the Frobenius norms of the four terms)."""
    _, b, c, _ = sys
    s_mat, r_mat, ar, qx, qz = _gm_coefficients(sys)
    tx = [ar.T @ x, x @ ar, -x @ b @ np.linalg.solve(s_mat, b.T @ x), qx]
    tz = [ar @ z, z @ ar.T, -z @ c.T @ np.linalg.solve(r_mat, c @ z), qz]

    def relative(terms):
        return np.linalg.norm(sum(terms)) / max(sum(np.linalg.norm(t) for t in terms), 1e-300)

    return {"x": relative(tx), "z": relative(tz)}


def gm_gamma_min(x: np.ndarray, z: np.ndarray) -> float:
    return float(np.sqrt(1.0 + np.max(np.abs(np.linalg.eigvals(x @ z)))))


def gm_central_controller(sys: SS, x: np.ndarray, z: np.ndarray, gamma: float) -> SS:
    """Central GM controller (Skogestad & Postlethwaite eqs. 9.66-9.70), positive feedback u = Ks y.

    F = -S^-1 (D'C + B'X), L = (1 - gamma^2) I + X Z,
    A_K = A + B F + gamma^2 L'^-1 Z C' (C + D F), B_K = gamma^2 L'^-1 Z C', C_K = B'X, D_K = -D'."""
    a, b, c, d = sys
    n, m = b.shape
    s_mat = np.eye(m) + d.T @ d
    f = -np.linalg.solve(s_mat, d.T @ c + b.T @ x)
    lmat = (1.0 - gamma**2) * np.eye(n) + x @ z
    lt_inv_zc = np.linalg.solve(lmat.T, z @ c.T)
    ak = a + b @ f + gamma**2 * lt_inv_zc @ (c + d @ f)
    bk = gamma**2 * lt_inv_zc
    ck = b.T @ x
    dk = -d.T
    return SS(ak, bk, ck, dk)


def lcf_robustness_norm(gs: SS, ks: SS, w) -> float:
    """max_w sigma_max([Ks; I] (I - Gs Ks)^-1 [I, Gs]) on a grid (positive feedback)."""
    g = freqresp(gs, w)
    k = freqresp(ks, w)
    p = g.shape[1]
    best = 0.0
    for gk, kk in zip(g, k):
        inv = np.linalg.inv(np.eye(p) - gk @ kk)
        mat = np.vstack([kk, np.eye(p)]) @ inv @ np.hstack([np.eye(p), gk])
        best = max(best, np.linalg.norm(mat, 2))
    return best


def glover_mcfarlane(gs: SS, gamma_factor: float = GAMMA_FACTOR, balance: bool = True) -> dict:
    """Full GM design on a (stable, if balance=True) shaped plant."""
    if balance:
        gs_b, hsv = balanced(gs)
    else:
        gs_b, hsv = gs, None
    x, z, residuals = gm_riccati(gs_b)
    gmin = gm_gamma_min(x, z)
    gamma = gamma_factor * gmin
    ks = gm_central_controller(gs_b, x, z, gamma)
    return {"shaped_realisation": gs_b, "hsv": hsv, "X": x, "Z": z, "residuals": residuals,
            "gamma_min": gmin, "gamma": gamma, "Ks": ks}


def normalized_lcf(sys: SS, z: np.ndarray) -> tuple[SS, SS]:
    """Normalised left coprime factors (N~, M~) with Gs = M~^-1 N~ and N~N~* + M~M~* = I.

    H = -(B D' + Z C') R^-1:  N~ = (A + HC, B + HD, R^-1/2 C, R^-1/2 D),  M~ = (A + HC, H, R^-1/2 C, R^-1/2)."""
    a, b, c, d = sys
    r_mat = np.eye(c.shape[0]) + d @ d.T
    h = -(b @ d.T + z @ c.T) @ np.linalg.inv(r_mat)
    r_mhalf = np.real(sla.inv(sla.sqrtm(r_mat)))
    a_f = a + h @ c
    n_t = SS(a_f, b + h @ d, r_mhalf @ c, r_mhalf @ d)
    m_t = SS(a_f, h, r_mhalf @ c, r_mhalf)
    return n_t, m_t


def hankel_norm(sys: SS) -> float:
    wc = sla.solve_continuous_lyapunov(sys.a, -sys.b @ sys.b.T)
    wo = sla.solve_continuous_lyapunov(sys.a.T, -sys.c.T @ sys.c)
    return float(np.sqrt(np.max(np.abs(np.linalg.eigvals(wc @ wo)))))


def gamma_min_via_hankel(sys: SS) -> float:
    """gamma_min = (1 - ||[N~ M~]||_H^2)^-1/2 (McFarlane & Glover), an independent route to rho(XZ)."""
    _, z, _ = gm_riccati(sys)
    n_t, m_t = normalized_lcf(sys, z)
    nm = SS(n_t.a, np.hstack([n_t.b, m_t.b]), n_t.c, np.hstack([n_t.d, m_t.d]))
    return float(1.0 / np.sqrt(1.0 - hankel_norm(nm) ** 2))


def sp_example_9_3() -> SS:
    """Skogestad & Postlethwaite (2005) Example 9.3: Gs = G W1, G = 200/((10s+1)(0.05s+1)^2), W1 = (s+2)/s.

    Textbook: gamma_min = 2.34."""
    g = series(series(first_order(0.0, 200.0, 10.0, 1.0), first_order(0.0, 1.0, 0.05, 1.0)),
               first_order(0.0, 1.0, 0.05, 1.0))
    w1 = ss([[0.0]], [[1.0]], [[2.0]], [[1.0]])  # (s + 2)/s
    return series(w1, g)


# --------------------------------------------------------------------------- delays, steps, PE
def phase_delay(h: np.ndarray, w: np.ndarray) -> np.ndarray:
    """-unwrap(phase(h(jw)))/w along the grid (grid starts near 0, so the unwrap anchors at ~0)."""
    return -np.unwrap(np.angle(h)) / w


def delay_stats(d: np.ndarray) -> dict:
    return {"mean": float(np.mean(d)), "min": float(np.min(d)), "max": float(np.max(d))}


def step_response_siso(sys: SS, i_in: int, i_out: int, t: np.ndarray) -> np.ndarray:
    """Exact step response of output i_out to a unit step on input i_in at uniformly spaced t (t[0]=0).

    Exact ZOH propagation (a step is held exactly), x_{k+1} = Ad x_k + Bd."""
    h = t[1] - t[0]
    n = sys.a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = sys.a * h
    aug[:n, n] = sys.b[:, i_in] * h
    e = sla.expm(aug)
    ad, bd = e[:n, :n], e[:n, n]
    c = sys.c[i_out]
    y = np.empty(t.size)
    xk = np.zeros(n)
    for k in range(t.size):
        y[k] = c @ xk + sys.d[i_out, i_in]
        xk = ad @ xk + bd
    return y


def step_value_at(sys: SS, i_in: int, i_out: int, tau: float) -> float:
    """Exact y(tau) for a unit step on input i_in (augmented matrix exponential)."""
    n = sys.a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = sys.a * tau
    aug[:n, n] = sys.b[:, i_in] * tau
    xk = sla.expm(aug)[:n, n]
    return float(sys.c[i_out] @ xk + sys.d[i_out, i_in])


def settling_time(sys: SS, i_in: int, i_out: int, horizon: float, h: float = 1e-5,
                  fraction: float = SETTLING_FRACTION, refine: bool = True) -> float:
    """Last time |y - y_final| > fraction |y_final|, y_final = DC gain (exact response).

    Scans an exact ZOH response on a grid of step h up to `horizon`, then (refine=True) locates the
    last crossing precisely with a bracketing root search on the exact continuous response."""
    yf = dcgain(sys)[i_out, i_in]
    n_steps = int(round(horizon / h))
    t = np.arange(n_steps + 1) * h
    y = step_response_siso(sys, i_in, i_out, t)
    thr = fraction * abs(yf)
    outside = np.abs(y - yf) > thr
    if not outside.any():
        return 0.0
    k = int(np.nonzero(outside)[0][-1])
    if k == t.size - 1:
        raise RuntimeError("response not settled within the horizon")
    if not refine:
        return float(t[k])
    from scipy.optimize import brentq

    def g(tau):
        return abs(step_value_at(sys, i_in, i_out, tau) - yf) - thr

    return float(brentq(g, t[k], t[k + 1], xtol=1e-13, rtol=1e-13))


def pe_coefficients(eta: float) -> np.ndarray:
    """Paper eq. 17 (3rd-order Lagrange extrapolation on d_i, d_{i-1}, d_{i-2}, d_{i-3} to t_i + eta dt)."""
    e = eta
    return np.array([
        1 + 11 / 6 * e + e**2 + e**3 / 6,
        -(3 * e + 5 / 2 * e**2 + e**3 / 2),
        3 / 2 * e + 2 * e**2 + e**3 / 2,
        -(e / 3 + e**2 / 2 + e**3 / 6),
    ])


def lagrange_extrapolation_coefficients(eta: float) -> np.ndarray:
    """The same from the Lagrange basis on nodes 0, -1, -2, -3 (generic construction)."""
    nodes = np.array([0.0, -1.0, -2.0, -3.0])
    out = np.empty(4)
    for k in range(4):
        others = np.delete(nodes, k)
        out[k] = np.prod(eta - others) / np.prod(nodes[k] - others)
    return out


def least_squares_pe_coefficients(eta: float, window: int, order: int = 3) -> np.ndarray:
    """The least-squares polynomial extrapolation over the last `window` samples (d_i, ..., d_{i-window+1}),
    built with numpy.polyfit: coefficient k is the order-`order` fit through the unit sample at -k (zeros
    elsewhere), evaluated at eta."""
    t = -np.arange(window, dtype=float)
    return np.array([np.polyval(np.polyfit(t, np.eye(window)[k], order), eta) for k in range(window)])


# --------------------------------------------------------------------------- full design
def design(constants: dict | None = None, w1=W1_PAPER, w2=W2_PAPER, gamma_factor=GAMMA_FACTOR,
           dt: float = DT, settling_h: float = 1e-5) -> dict:
    """Everything the `marths design --json` output contains, computed independently.

    Returns a dict with numpy objects (SS tuples, arrays); see `design_as_schema` for JSON-like."""
    constants = constants or load_constants()
    g = nominal_plant(constants)
    w1s, w2s = w1_ss(w1), w2_ss(w2)
    gs = series(series(w1s, g), w2s)  # W2 G W1 : 12 states
    gm = glover_mcfarlane(gs, gamma_factor)
    ks = gm["Ks"]
    k = negate(series(series(w2s, ks), w1s))  # K = -(W1 Ks W2)
    t_cl = feedback_negative(g, k)

    w = DELAY_GRID
    t_w = freqresp(t_cl, w)
    g_w = freqresp(g, w)
    cl_d = [phase_delay(t_w[:, i, i], w) for i in range(2)]
    ol_d = [phase_delay(g_w[:, i, i], w) for i in range(2)]
    cl_stats = [delay_stats(d) for d in cl_d]
    ol_stats = [delay_stats(d) for d in ol_d]

    st_cl = [settling_time(t_cl, i, i, horizon=0.5, h=settling_h) for i in range(2)]
    st_ol = [settling_time(g, i, i, horizon=2.0, h=settling_h) for i in range(2)]
    tau = np.array([s["mean"] for s in cl_stats])
    eta = tau / dt
    return {
        "dt": dt, "w1": w1, "w2": w2, "gamma_factor": gamma_factor,
        "gamma_min": gm["gamma_min"], "gamma": gm["gamma"],
        "riccati_relative_residual": gm["residuals"],
        "plant": g, "w1_ss": w1s, "w2_ss": w2s, "shaped_plant": gs,
        "shaped_plant_balanced": gm["shaped_realisation"], "hsv": gm["hsv"],
        "X": gm["X"], "Z": gm["Z"], "Ks": ks, "controller": k, "closed_loop": t_cl,
        "delay_band_rad_s": DELAY_BAND, "delay_grid_rad_s": w,
        "closed_loop_delay_curves": cl_d, "open_loop_delay_curves": ol_d,
        "closed_loop_delay_s": {key: [s[key] for s in cl_stats] for key in ("mean", "min", "max")},
        "open_loop_delay_s": {key: [s[key] for s in ol_stats] for key in ("mean", "min", "max")},
        "settling_time_2pct_s": {"controlled": st_cl, "open_loop": st_ol},
        "open_loop_steady_state": [float(dcgain(g)[i, i]) for i in range(2)],
        "eta": eta, "pe_coefficients": np.array([pe_coefficients(e) for e in eta]),
    }


if __name__ == "__main__":  # quick report
    r = design()
    np.set_printoptions(precision=6, suppress=False)
    for key in ("gamma_min", "gamma", "riccati_relative_residual", "closed_loop_delay_s", "open_loop_delay_s",
                "settling_time_2pct_s", "open_loop_steady_state", "eta", "pe_coefficients"):
        print(key, r[key])
