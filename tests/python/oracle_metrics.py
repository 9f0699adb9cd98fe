"""Independent numpy implementation of the benchmark's evaluation criteria J1-J10.

Written from docs/benchmark.md "Evaluation criteria" (standard deviations with N - 1, whole
record):
- J1_i: the lag m (samples) that maximises the raw cross-correlation c(m) = sum_n y[n + m] x[n] of the target
  x = ns.x_target_i and the measurement y = plant.x_meas_i (no mean removal, no normalisation), positive when
  the measurement lags, searched over |m| <= 1024 samples; times 1000/fs ms (fs = 1024 Hz).
- J2_i = 100 std(xm - xt)/std(xt); J3_i = 100 max|xm - xt|/max|xt|.
- J4_i: as J1 with the estimated actuator displacement plant.x_act_est_i.
- J5/J6 [x, theta]: as J2/J3 of the interface estimate (plant.x_est, plant.theta_est) against the NS
  (ns.x, ns.theta).
- J7/J9 [x, theta]: the same estimate against the reference structure (ref.x, ref.theta).
- J8/J10 [x2, theta2, x3, theta3]: the NS against the reference.
Keys are named as `marths metrics --json` names them: J1_1, J1_2, ..., J5_x, J5_theta, ..., J8_x2, J8_theta2,
J8_x3, J8_theta3, J10_... .
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

FS_HZ = 1024.0
MAX_LAG = 1024  # samples (1 s)
ACTUATORS = ("1", "2")
INTERFACE = ("x", "theta")
STOREYS = ("x2", "theta2", "x3", "theta3")


def read_results_csv(path: Path) -> dict:
    """Columns of a results CSV by header name, parsed with Python's correctly rounded float()."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [row for row in reader if row]
    cols = list(zip(*rows))
    return {name: np.array([float(v) for v in col]) for name, col in zip(header, cols)}


def std1(v) -> float:
    return float(np.std(np.asarray(v, dtype=float), ddof=1))


def rms_error_pct(a, ref) -> float:
    """100 std(a - ref) / std(ref), N - 1."""
    a, ref = np.asarray(a, float), np.asarray(ref, float)
    return 100.0 * std1(a - ref) / std1(ref)


def peak_error_pct(a, ref) -> float:
    """100 max|a - ref| / max|ref|."""
    a, ref = np.asarray(a, float), np.asarray(ref, float)
    return 100.0 * float(np.max(np.abs(a - ref))) / float(np.max(np.abs(ref)))


def xcorr(x, y, max_lag: int = MAX_LAG):
    """(lags, c) with c(m) = sum_n y[n + m] x[n] for |m| <= max_lag (raw, no mean removal)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = min(len(x), len(y))
    x, y = x[:n], y[:n]
    L = min(max_lag, n - 1)
    lags = np.arange(-L, L + 1)
    c = np.empty(len(lags))
    for i, m in enumerate(lags):
        if m >= 0:
            c[i] = np.dot(y[m:], x[: n - m])
        else:
            c[i] = np.dot(y[: n + m], x[-m:])
    return lags, c


def delay_samples(target, measured, max_lag: int = MAX_LAG) -> int:
    """The lag maximising the cross-correlation; positive when `measured` lags `target`.
    (An exact tie, which real records do not produce, goes to the smallest |m|, negative first.)"""
    lags, c = xcorr(target, measured, max_lag)
    best = np.flatnonzero(c == c.max())
    cand = sorted(lags[best].tolist(), key=lambda m: (abs(m), m))
    return int(cand[0])


def delay_ms(target, measured, fs_hz: float = FS_HZ) -> float:
    return delay_samples(target, measured) * 1000.0 / fs_hz


def metrics(cols: dict, plant: str = "plant", ns: str = "ns", ref: str = "ref", fs_hz: float = FS_HZ) -> dict:
    """J1-J10 of a recording (columns `instance.variable`)."""
    g = lambda inst, var: np.asarray(cols[f"{inst}.{var}"], float)  # noqa: E731
    out = {}
    for a in ACTUATORS:
        xt, xm, xe = g(ns, f"x_target_{a}"), g(plant, f"x_meas_{a}"), g(plant, f"x_act_est_{a}")
        out[f"J1_{a}"] = delay_ms(xt, xm, fs_hz)
        out[f"J2_{a}"] = rms_error_pct(xm, xt)
        out[f"J3_{a}"] = peak_error_pct(xm, xt)
        out[f"J4_{a}"] = delay_ms(xt, xe, fs_hz)
    est = {"x": g(plant, "x_est"), "theta": g(plant, "theta_est")}
    for q in INTERFACE:
        out[f"J5_{q}"] = rms_error_pct(est[q], g(ns, q))
        out[f"J6_{q}"] = peak_error_pct(est[q], g(ns, q))
        out[f"J7_{q}"] = rms_error_pct(est[q], g(ref, q))
        out[f"J9_{q}"] = peak_error_pct(est[q], g(ref, q))
    for q in STOREYS:
        out[f"J8_{q}"] = rms_error_pct(g(ns, q), g(ref, q))
        out[f"J10_{q}"] = peak_error_pct(g(ns, q), g(ref, q))
    return out
