"""Independent numpy oracle for the marths_structure FMU (and the coupler kinematics).

Written from docs/benchmark.md ("Reference structure", "Partition", "Coupler kinematics") and the
benchmark data in <repo>/data only; it shares no code with the Rust crates.

* 29 equations, K and M from data/frame/REF_{K,M}_matrix_29dof.csv (N, m, kg; lumped M, singular).
* Rayleigh damping C = a0 M + a1 K (a0, a1 from benchmark_constants.json "reference_rayleigh").
* Influence vector Gamma: ones at the 1-based DOFs 27, 26, 13.
* Numerical substructure: K_N = K - KP, C_N = C - CP on the entries (27, 29, 21) x (27, 29, 21),
  M_N = M with M(27, 27) reduced by MP_diag_before_zeroing[0]; its ground load uses M_N.
* Load of step k: P_k = -M Gamma ag_k - F_k with F = f_x at DOF 27, m_j7 at 21, m_j6 at 29 (NS only).
* Newmark average acceleration (gamma 1/2, beta 1/4) from rest with A = 0, effective-stiffness form
  U_k = Kbar^-1 (P_k + M (a0 U + a2 V + a3 A) + C (a1 U + a4 V + a5 A)), Kbar = K + a0 M + a1 C.
* Outputs: x = 1000 U27 (mm), theta = -U21, x2 = U26, theta2 = U22, x3 = U13, theta3 = U3.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data"
DT = 1.0 / 1024.0

# 1-based DOF numbers of the benchmark (docs/benchmark.md "Reference structure")
DOF_STOREY_1_X = 27
DOF_STOREY_2_X = 26
DOF_STOREY_3_X = 13
DOF_JOINT_7_ROT = 21
DOF_JOINT_6_ROT = 29
DOF_JOINT_12_ROT = 22
DOF_JOINT_16_ROT = 3
INFLUENCE_DOFS = (27, 26, 13)
PS_DOFS = (27, 29, 21)

OUTPUT_NAMES = ("x", "theta", "x2", "theta2", "x3", "theta3")

RECORD_FILES = {
    "el-centro": "ElCentroAccelNoScaling.csv",
    "kobe": "KobeAccelNoScaling.csv",
    "morgan-hill": "MorganAccelNoScaling.csv",
}


def i0(dof_1based: int) -> int:
    return dof_1based - 1


def load_constants() -> dict:
    with open(DATA / "benchmark_constants.json") as f:
        return json.load(f)


@dataclass
class Frame:
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    ground: np.ndarray  # M Gamma (M_N Gamma for the NS)


def reference_frame(constants: dict | None = None) -> Frame:
    c = constants or load_constants()
    K = np.loadtxt(DATA / "frame" / "REF_K_matrix_29dof.csv", delimiter=",")
    M = np.loadtxt(DATA / "frame" / "REF_M_matrix_29dof.csv", delimiter=",")
    assert K.shape == (29, 29) and M.shape == (29, 29)
    ray = c["reference_rayleigh"]
    C = ray["a0"] * M + ray["a1"] * K
    gamma = np.zeros(29)
    for d in INFLUENCE_DOFS:
        gamma[i0(d)] = 1.0
    return Frame(M=M, C=C, K=K, ground=M @ gamma)


def substructure_frame(constants: dict | None = None) -> Frame:
    c = constants or load_constants()
    ref = reference_frame(c)
    ps = c["ideal_PS"]
    assert tuple(ps["dofs_1based"]) == PS_DOFS
    idx = np.array([i0(d) for d in PS_DOFS])
    K = ref.K.copy()
    C = ref.C.copy()
    M = ref.M.copy()
    K[np.ix_(idx, idx)] -= np.array(ps["KP"])
    C[np.ix_(idx, idx)] -= np.array(ps["CP"])
    M[i0(27), i0(27)] -= ps["MP_diag_before_zeroing"][0]
    gamma = np.zeros(29)
    for d in INFLUENCE_DOFS:
        gamma[i0(d)] = 1.0
    return Frame(M=M, C=C, K=K, ground=M @ gamma)


def loads(frame: Frame, ag: np.ndarray, f_x=None, m_j7=None, m_j6=None) -> np.ndarray:
    """P_k (n_steps x 29): -M Gamma ag_k - F_k."""
    ag = np.asarray(ag, dtype=float)
    n = ag.size
    P = -np.outer(ag, frame.ground)
    for dof, f in ((DOF_STOREY_1_X, f_x), (DOF_JOINT_7_ROT, m_j7), (DOF_JOINT_6_ROT, m_j6)):
        if f is not None:
            P[:, i0(dof)] -= np.broadcast_to(np.asarray(f, dtype=float), (n,))
    return P


def newmark(frame: Frame, P: np.ndarray, dt: float = DT, gamma: float = 0.5, beta: float = 0.25) -> np.ndarray:
    """Displacements U_k (n_steps x 29) for the loads P_k, from rest (U = V = A = 0)."""
    a0 = 1.0 / (beta * dt * dt)
    a1 = gamma / (beta * dt)
    a2 = 1.0 / (beta * dt)
    a3 = 1.0 / (2.0 * beta) - 1.0
    a4 = gamma / beta - 1.0
    a5 = dt / 2.0 * (gamma / beta - 2.0)
    a6 = dt * (1.0 - gamma)
    a7 = gamma * dt
    M, C, K = frame.M, frame.C, frame.K
    kbar = scipy.linalg.lu_factor(K + a0 * M + a1 * C)
    n = P.shape[0]
    U = np.zeros((n, 29))
    u = np.zeros(29)
    v = np.zeros(29)
    a = np.zeros(29)
    for k in range(n):
        r = P[k] + M @ (a0 * u + a2 * v + a3 * a) + C @ (a1 * u + a4 * v + a5 * a)
        u_new = scipy.linalg.lu_solve(kbar, r)
        a_new = a0 * (u_new - u) - a2 * v - a3 * a
        v = v + a6 * a + a7 * a_new
        a = a_new
        u = u_new
        U[k] = u
    return U


def outputs(U: np.ndarray) -> dict[str, np.ndarray]:
    return {
        "x": 1000.0 * U[:, i0(DOF_STOREY_1_X)],
        "theta": -U[:, i0(DOF_JOINT_7_ROT)],
        "x2": U[:, i0(DOF_STOREY_2_X)],
        "theta2": U[:, i0(DOF_JOINT_12_ROT)],
        "x3": U[:, i0(DOF_STOREY_3_X)],
        "theta3": U[:, i0(DOF_JOINT_16_ROT)],
    }


def record(name: str) -> tuple[np.ndarray, np.ndarray]:
    data = np.loadtxt(DATA / "ground_motions" / RECORD_FILES[name], delimiter=",", skiprows=1)
    return data[:, 0], data[:, 1]


def sampled_record(name: str, n_steps: int, scale: float, dt: float = DT) -> np.ndarray:
    """scale * record linearly interpolated at k dt, k = 0 .. n_steps-1 (end values held)."""
    t, a = record(name)
    return scale * np.interp(np.arange(n_steps) * dt, t, a)


def actuator_targets_mm(x_mm: np.ndarray, theta: np.ndarray, constants: dict | None = None):
    """x_ti = 1000 (x + dv (cos(theta + alpha_i) - cos alpha_i)), x in m, result in mm."""
    c = (constants or load_constants())["coupler"]
    dv = c["dv"]
    out = []
    for alpha_deg in (c["alpha1_deg"], c["alpha2_deg"]):
        al = np.deg2rad(alpha_deg)
        out.append(1000.0 * (np.asarray(x_mm) / 1000.0 + dv * (np.cos(np.asarray(theta) + al) - np.cos(al))))
    return out[0], out[1]
