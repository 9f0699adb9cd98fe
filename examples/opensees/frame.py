"""The benchmark frame in OpenSees, its physical substructure reached through `marths serve`.

The numerical substructure is the reference frame's 29 equations (SAP2000 matrices shipped in
data/frame/) minus the ideal physical substructure (the middle bay of storey 1, on equations 27,
29, 21), as docs/benchmark.md "Partition" describes. It is built from those matrices, not from
members: one node with one DOF per equation (ndm = ndf = 1); every non-zero off-diagonal entry
K(i, j), C(i, j) is a zeroLength element between nodes i and j with an Elastic material
E = -K(i, j), eta = -C(i, j), and every row sum a zeroLength element to a fixed node, so that
the assembled stiffness and damping are K_N and C_N exactly. Under NewmarkExplicit each rotational
equation gets a small rotary inertia (`ROTARY_INERTIA`) so that the integrator is stable. The rotational equations (the 14
massless ones) are measured counter-clockwise here (SAP2000's are clockwise), so the interface
rotation is the usual OpenSees 2D rotation. The ground load is -M_N Gamma ag(t), Gamma being 1 on
the three storey translations.

The specimen is one of:

* ``client``: a genericClient element on the interface DOFs (horizontal displacement of storey 1,
  rotation of joint 7), served by ``marths serve --port PORT``;
* ``ideal``: the ideal physical substructure the partition removed (its stiffness, damping and
  mass): the whole reference frame;
* ``specimen``: the laboratory specimen's stiffness statically condensed to the interface DOFs.

Run: python examples/opensees/frame.py --specimen client --port 8090 --out hybrid.csv
(``--integrator alpha-os`` for AlphaOS instead of NewmarkExplicit; ``--eigen 3`` for the
frequencies.)
"""

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
DT = 1.0 / 1024.0
# 0-based equations of the quantities recorded (docs/benchmark.md "Reference structure").
STOREY_1_X, STOREY_2_X, STOREY_3_X = 26, 25, 12
JOINT_7_ROT, JOINT_6_ROT, JOINT_12_ROT, JOINT_16_ROT = 20, 28, 21, 2
IDEAL_PS_EQS = [26, 28, 20]
# Rotary inertia given to each rotational (massless) equation under NewmarkExplicit, kg*m^2: the
# explicit integrator needs mass on every DOF, and with this one its step 1/1024 s is stable (the
# highest frequency is then 1815 rad/s); it lowers the first three frequencies by 0.07, 0.52 and
# 0.0001 %. AlphaOS (operator splitting, implicit in the initial stiffness) needs none.
ROTARY_INERTIA = 5.0
INTEGRATORS = {"newmark-explicit": ("NewmarkExplicit", 0.5), "alpha-os": ("AlphaOS", 1.0)}


def import_opensees():
    """openseespy's module. The Linux wheel (openseespylinux) ships libblas.so.3 and its other
    libraries in its own lib/ folder, which the loader does not search: without Debian's
    libblas3 and liblapack3 (or that folder on LD_LIBRARY_PATH) they are loaded here first."""
    try:
        import openseespy.opensees as ops
    except (ImportError, RuntimeError):
        import ctypes
        import importlib.util

        spec = importlib.util.find_spec("openseespylinux")
        if spec is None or spec.origin is None:
            raise
        lib = Path(spec.origin).parent / "lib"
        for name in ["libquadmath.so.0", "libgfortran.so.4", "libgomp.so.1", "libblas.so.3",
                     "liblapack.so.3"]:
            if (lib / name).exists():
                ctypes.CDLL(str(lib / name), mode=ctypes.RTLD_GLOBAL)
        import openseespy.opensees as ops
    return ops


def matrices(specimen, rotary_inertia=ROTARY_INERTIA):
    """K, C, M (29 x 29) of the OpenSees model, rotations counter-clockwise, and the list of
    extra elements' matrices: [(equations, K_e, C_e)] (the ordinary specimen element)."""
    K = np.loadtxt(REPO / "data/frame/REF_K_matrix_29dof.csv", delimiter=",")
    M = np.loadtxt(REPO / "data/frame/REF_M_matrix_29dof.csv", delimiter=",")
    c = json.loads((REPO / "data/benchmark_constants.json").read_text())
    ray = c["reference_rayleigh"]
    C = ray["a0"] * M + ray["a1"] * K
    ps = c["ideal_PS"]
    KP, CP = np.array(ps["KP"]), np.array(ps["CP"])
    ix = np.ix_(IDEAL_PS_EQS, IDEAL_PS_EQS)
    KN, CN, MN = K.copy(), C.copy(), M.copy()
    KN[ix] -= KP
    CN[ix] -= CP
    MN[STOREY_1_X, STOREY_1_X] -= ps["MP_diag_before_zeroing"][0]
    # Counter-clockwise rotations: flip the sign of every massless (rotational) equation.
    d = np.where(np.diag(M) > 0, 1.0, -1.0)
    D = np.diag(d)
    KN, CN = D @ KN @ D, D @ CN @ D
    extra = []
    if specimen == "ideal":
        De = np.diag(d[IDEAL_PS_EQS])
        extra.append((IDEAL_PS_EQS, De @ KP @ De, De @ CP @ De))
        MN = M.copy()
    elif specimen == "specimen":
        f = c["physical_frame_5dof"]
        K5, G = np.array(f["K5"]), np.array(f["condensation_G(-inv(Koo)Kot)"])
        Ks = K5[:2, :2] + K5[:2, 2:] @ G
        Ks = 0.5 * (Ks + Ks.T)
        extra.append(([STOREY_1_X, JOINT_7_ROT], Ks, np.zeros((2, 2))))
    MN = MN + np.diag(np.where(np.diag(M) > 0, 0.0, rotary_inertia))
    return KN, CN, MN, extra, d


def assembled(specimen, rotary_inertia=ROTARY_INERTIA):
    """The model's K, C, M as assembled (for the reference computations)."""
    KN, CN, MN, extra, d = matrices(specimen, rotary_inertia)
    K, C = KN.copy(), CN.copy()
    for eqs, Ke, Ce in extra:
        K[np.ix_(eqs, eqs)] += Ke
        C[np.ix_(eqs, eqs)] += Ce
    return K, C, MN, d


def build(ops, specimen, port=None, host="127.0.0.1", integrator="newmark-explicit"):
    """Builds the model in the openseespy module `ops` (with the rotary inertia that
    `integrator` needs); returns the node of each equation and the masses."""
    inertia = ROTARY_INERTIA if integrator == "newmark-explicit" else 0.0
    KN, CN, MN, extra, _ = matrices(specimen, inertia)
    n = KN.shape[0]
    ops.wipe()
    ops.model("basic", "-ndm", 1, "-ndf", 1)
    nodes = [i + 1 for i in range(n)]
    ground = n + 1
    for nd in nodes:
        ops.node(nd, 0.0)
    ops.node(ground, 0.0)
    ops.fix(ground, 1)
    for i in range(n):
        if MN[i, i] > 0:
            ops.mass(nodes[i], MN[i, i])
    tag = [0]

    def spring(a, b, k, eta):
        tag[0] += 1
        ops.uniaxialMaterial("Elastic", tag[0], float(k), float(eta))
        ops.element("zeroLength", tag[0], a, b, "-mat", tag[0], "-dir", 1)

    def springs(eqs, Km, Cm):
        m = len(eqs)
        for i in range(m):
            for j in range(i + 1, m):
                if Km[i, j] != 0.0 or Cm[i, j] != 0.0:
                    spring(nodes[eqs[i]], nodes[eqs[j]], -Km[i, j], -Cm[i, j])
            kg, cg = Km[i].sum(), Cm[i].sum()
            if kg != 0.0 or cg != 0.0:
                spring(ground, nodes[eqs[i]], kg, cg)

    springs(list(range(n)), KN, CN)
    for eqs, Ke, Ce in extra:
        springs(eqs, Ke, Ce)
    if specimen == "client":
        tag[0] += 1
        ops.element(
            "genericClient", tag[0],
            "-node", nodes[STOREY_1_X], nodes[JOINT_7_ROT],
            "-dof", 1, "-dof", 1,
            "-server", int(port), host,
        )
    return nodes, MN


def record(name):
    """Ground acceleration (times, m/s^2) of a record shipped in data/ground_motions/."""
    files = {
        "el-centro": "ElCentroAccelNoScaling.csv",
        "kobe": "KobeAccelNoScaling.csv",
        "morgan-hill": "MorganAccelNoScaling.csv",
    }
    path = REPO / "data/ground_motions" / files.get(name, name)
    a = np.loadtxt(path, delimiter=",", skiprows=1)
    return a[:, 0], a[:, 1]


def frequencies(ops, count):
    """The first `count` natural frequencies (rad/s) of the model built in `ops`."""
    lam = ops.eigen("-fullGenLapack", count)
    return np.sqrt(np.array(lam))


def run(ops, nodes, MN, rec="el-centro", scale=0.4, duration=None, out=None,
        integrator="newmark-explicit"):
    """Integrates the built model under `rec` x `scale` at 1/1024 s from rest (NewmarkExplicit
    with gamma = 1/2, or AlphaOS with alpha = 1); returns the response columns (the structure
    FMU's names and units) and the wall time."""
    t, ag = record(rec)
    steps = int(round(t[-1] / DT)) if duration is None else int(round(duration / DT))
    ops.timeSeries("Path", 1, "-time", *t.tolist(), "-values", *ag.tolist(), "-factor", scale)
    ops.pattern("Plain", 1, 1)
    for eq in (STOREY_1_X, STOREY_2_X, STOREY_3_X):
        ops.load(nodes[eq], -MN[eq, eq])
    ops.constraints("Plain")
    ops.numberer("Plain")
    ops.system("FullGeneral")
    ops.algorithm("Linear")
    ops.integrator(*INTEGRATORS[integrator])
    ops.analysis("Transient")
    u = lambda eq: ops.nodeDisp(nodes[eq], 1)  # noqa: E731
    # theta: the interface rotation, counter-clockwise as the structure FMU's `theta`;
    # theta2, theta3 clockwise as the FMU's (SAP2000's) rotations.
    names = ["time", "x", "theta", "x2", "theta2", "x3", "theta3"]
    rows = [[0.0] * len(names)]
    start = time.perf_counter()
    for k in range(1, steps + 1):
        if ops.analyze(1, DT) != 0:
            raise RuntimeError(f"OpenSees failed at step {k} (t = {k * DT} s)")
        rows.append([k * DT, 1000.0 * u(STOREY_1_X), u(JOINT_7_ROT), u(STOREY_2_X),
                     -u(JOINT_12_ROT), u(STOREY_3_X), -u(JOINT_16_ROT)])
    wall = time.perf_counter() - start
    if out is not None:
        with open(out, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(names)
            w.writerows(rows)
    return dict(zip(names, np.array(rows).T)), wall


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--specimen", choices=["client", "ideal", "specimen"], default="client")
    p.add_argument("--port", type=int, help="marths serve's port (--specimen client)")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--record", default="el-centro")
    p.add_argument("--scale", type=float, default=0.4)
    p.add_argument("--duration", type=float, help="seconds (default: the whole record)")
    p.add_argument("--integrator", choices=list(INTEGRATORS), default="newmark-explicit")
    p.add_argument("--eigen", type=int, metavar="N", help="print the first N frequencies and stop")
    p.add_argument("--out", help="response CSV")
    a = p.parse_args()
    ops = import_opensees()

    if a.eigen:
        build(ops, "specimen" if a.specimen == "client" else a.specimen,
              integrator=a.integrator)
        print(" ".join(f"{w:.6f}" for w in frequencies(ops, a.eigen)))
        return
    nodes, MN = build(ops, a.specimen, a.port, a.host, a.integrator)
    resp, wall = run(ops, nodes, MN, a.record, a.scale, a.duration, a.out, a.integrator)
    span = resp["time"][-1]
    print(f"{len(resp['time']) - 1} steps ({span:.3f} s) in {wall:.2f} s: "
          f"{span / wall:.2f} x real time; peak x2 {np.abs(resp['x2']).max():.6g} m")
    ops.wipe()


if __name__ == "__main__":
    main()
