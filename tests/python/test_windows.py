"""The win64 binaries of the shipped FMUs, run under wine (docs/platforms.md).

What is shown:
* every FMU in dist/ and in the SSPs has binaries/linux64/<id>.so and binaries/win64/<id>.dll;
* fmpy's validate_fmu and `fmutool -check` (fmu-manipulation-toolbox) are clean on them;
* each DLL exports the 34 FMI 2.0 Co-Simulation functions and imports Windows system DLLs only;
* the benchmark system (structure "ns", plant, controller, structure "ref", with the parameters of
  the SSD that `marths package` writes) runs under wine through the win64 DLLs, and its outputs
  equal those of the linux64 .so of the same build within WINE_VS_LINUX_RTOL. Both runs go
  through the same small C master (scripts/win64/cosim_harness.c), compiled for each platform, so
  the comparison stays valid whatever the FMUs compute;
* under wine the structure reads its records from resources/: its fmuResourceLocation is a
  percent-encoded URI of a folder on drive C: with spaces in its name, the FMU logs the decoded
  Windows path, and a probe copy of the FMU whose shipped El Centro record has every acceleration
  doubled gives exactly twice the applied ground acceleration (a record from the binary's own
  copy would give the same as the shipped FMU).

El Centro is quiet (zero acceleration) until RECORD_MOTION_S; the run covers that and 1 s of motion.

Wine and the MinGW compiler live in the Debian chroot of scripts/win64/chroot.sh. Where this
machine cannot host it (not root, no mount namespaces, under 10 GB free to create it), the tests
that need it are skipped with that reason; elsewhere missing win64 binaries are a failure.

Run: cd <repo> && bash scripts/win64/build.sh && ./target/release/marths package --out dist &&
     MARTHS_DIST=$PWD/dist .venv/bin/python -m pytest tests/python/test_windows.py -q -rs
"""
from __future__ import annotations

import csv
import io
import shutil
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath, PureWindowsPath

import numpy as np
import pytest

from conformance_lib import FMI2_FUNCTIONS

REPO = Path(__file__).resolve().parents[2]
CHROOT_SH = REPO / "scripts" / "win64" / "chroot.sh"
HARNESS_C = REPO / "scripts" / "win64" / "cosim_harness.c"
FMU_IDS = ("marths_controller", "marths_plant", "marths_structure")

# win64 (MinGW-w64 + msvcrt libm) vs linux64 (glibc libm) of the same source: max |w - l| over a
# run, relative to max |l| of that output. The libms differ in the last digits (about 1e-13 was
# measured); 1e-9 leaves room for their accumulation over the run, not for a model difference.
WINE_VS_LINUX_RTOL = 1e-9
# The shipped record and the probe with doubled accelerations must give visibly different motion.
PROBE_MIN_RELATIVE_CHANGE = 0.5
RECORD_FILE = "ElCentroAccelNoScaling.csv"
RUN_AFTER_MOTION_S = 1.0
# Where the test's folder appears inside wine: on drive C:, with spaces (percent-encoded in URIs).
WINE_DIR = PureWindowsPath("C:/marths wine test")
WINE_DIR_IN_CHROOT = "/opt/marths/wine/drive_c/marths wine test"
# Windows' own DLLs (and the api-ms-win-* API sets) that a win64 binary may import.
WINDOWS_SYSTEM_DLLS = {"kernel32.dll", "ntdll.dll", "msvcrt.dll", "ucrtbase.dll", "advapi32.dll", "bcrypt.dll",
                       "bcryptprimitives.dll", "userenv.dll", "ws2_32.dll", "shell32.dll", "ole32.dll", "user32.dll"}
WINE_TIMEOUT_S = 900


# --------------------------------------------------------------------------- the chroot
def _unfit_reason() -> str | None:
    proc = subprocess.run(["bash", str(CHROOT_SH), "check"], capture_output=True, text=True)
    if proc.returncode == 0:
        return None
    if proc.returncode == 2:
        return proc.stdout.strip()
    pytest.fail(f"scripts/win64/chroot.sh check failed ({proc.returncode}): {proc.stdout}{proc.stderr}", pytrace=False)


@pytest.fixture(scope="module")
def chroot() -> None:
    """The build chroot with wine, created if missing (about 4 minutes), or a skip with the reason."""
    reason = _unfit_reason()
    if reason:
        pytest.skip(f"this machine cannot host the win64 chroot with wine: {reason}")
    proc = subprocess.run(["bash", str(CHROOT_SH), "ensure"], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail(f"scripts/win64/chroot.sh ensure failed:\n{proc.stderr}", pytrace=False)


def in_chroot(command: list[str], binds: list[tuple[Path, str]], timeout: float = WINE_TIMEOUT_S) -> str:
    """Runs `command` in the chroot with host folders mounted (read-write); returns its stdout."""
    args = ["bash", str(CHROOT_SH), "run"]
    for host, inside in binds:
        args += ["--bind", str(host), inside, "rw"]
    proc = subprocess.run(args + ["--", *command], capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        pytest.fail(f"in the chroot, {command} exited with {proc.returncode}\nstdout:\n{proc.stdout[-4000:]}"
                    f"\nstderr:\n{proc.stderr[-4000:]}", pytrace=False)
    return proc.stdout


# --------------------------------------------------------------------------- the FMUs
@pytest.fixture(scope="module")
def win64_dist(dist) -> Path:
    """dist/, whose FMUs must have win64 binaries wherever the chroot can be hosted."""
    reason = _unfit_reason()
    if reason:
        pytest.skip(f"no win64 binaries are built on this machine: {reason}")
    missing = []
    for ident in FMU_IDS:
        with zipfile.ZipFile(dist / f"{ident}.fmu") as z:
            if f"binaries/win64/{ident}.dll" not in z.namelist():
                missing.append(ident)
    if missing:
        pytest.fail(f"{missing} in {dist} have no binaries/win64: build them with `bash scripts/win64/build.sh`, "
                    "then `./target/release/marths package --out dist`", pytrace=False)
    return dist


def test_every_shipped_fmu_has_linux64_and_win64_binaries(win64_dist):
    fmus = {ident: (win64_dist / f"{ident}.fmu").read_bytes() for ident in FMU_IDS}
    for ident, data in fmus.items():
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            binaries = sorted(n for n in z.namelist() if n.startswith("binaries/") and not n.endswith("/"))
            assert binaries == [f"binaries/linux64/{ident}.so", f"binaries/win64/{ident}.dll"], binaries
            assert z.read(f"binaries/win64/{ident}.dll")[:2] == b"MZ", f"{ident}.dll is not a PE file"
            doc = z.read("documentation/index.html").decode()
            assert "binaries for linux64, win64" in doc, doc[:400]
    for ssp, used in (("benchmark.ssp", FMU_IDS), ("tracking.ssp", FMU_IDS)):
        with zipfile.ZipFile(win64_dist / ssp) as z:
            for ident in used:
                assert z.read(f"resources/{ident}.fmu") == fmus[ident], f"{ssp} carries another {ident}.fmu"


@pytest.mark.parametrize("ident", FMU_IDS)
def test_fmpy_validate_fmu_is_clean_on_the_multi_platform_fmu(win64_dist, ident):
    from fmpy.validation import validate_fmu
    problems = validate_fmu(str(win64_dist / f"{ident}.fmu"))
    assert problems == [], f"validate_fmu({ident}.fmu): {problems}"


@pytest.mark.parametrize("ident", FMU_IDS)
def test_fmutool_check_is_clean_on_the_multi_platform_fmu(win64_dist, ident):
    fmutool = Path(sys.executable).parent / "fmutool"
    assert fmutool.is_file(), f"{fmutool} missing: install tests/python/requirements.txt (bash scripts/setup.sh)"
    path = str(win64_dist / f"{ident}.fmu")
    check = subprocess.run([str(fmutool), "-input", path, "-check"], capture_output=True, text=True, timeout=300)
    out = check.stdout + check.stderr
    assert check.returncode == 0, out
    assert "This FMU seems to be compliant with FMI-2.0." in out, out
    assert "No semantic error against the FMI-2 standard." in out, out
    complaints = [line for line in out.splitlines() if not line.startswith("INFO ")]
    assert not complaints, out
    summary = subprocess.run([str(fmutool), "-input", path, "-summary"], capture_output=True, text=True, timeout=300)
    platforms = summary.stdout + summary.stderr
    assert "- linux64" in platforms and "- win64" in platforms, platforms


@pytest.mark.parametrize("ident", FMU_IDS)
def test_dll_exports_the_34_functions_and_imports_only_windows_dlls(win64_dist, chroot, tmp_path, ident):
    with zipfile.ZipFile(win64_dist / f"{ident}.fmu") as z:
        (tmp_path / f"{ident}.dll").write_bytes(z.read(f"binaries/win64/{ident}.dll"))
    dump = in_chroot(["x86_64-w64-mingw32-objdump", "-p", f"/mnt/dll/{ident}.dll"], [(tmp_path, "/mnt/dll")])
    exports, imports, in_exports = set(), set(), False
    for line in dump.splitlines():
        if "[Ordinal/Name Pointer] Table" in line:
            in_exports = True
        elif in_exports and line.strip().startswith("["):  # "[   0] +base[   1]  0000 fmi2CancelStep"
            exports.add(line.split()[-1])
        elif in_exports and not line.strip():
            in_exports = False
        if line.strip().startswith("DLL Name:"):
            imports.add(line.split(":", 1)[1].strip().lower())
    assert set(FMI2_FUNCTIONS) <= exports, f"{ident}.dll does not export {sorted(set(FMI2_FUNCTIONS) - exports)}"
    assert exports == set(FMI2_FUNCTIONS), f"{ident}.dll exports more: {sorted(exports - set(FMI2_FUNCTIONS))}"
    foreign = sorted(d for d in imports if d not in WINDOWS_SYSTEM_DLLS and not d.startswith("api-ms-win-"))
    assert imports and not foreign, f"{ident}.dll imports non-system DLLs {foreign} (all: {sorted(imports)})"


# --------------------------------------------------------------------------- the co-simulation plan
@dataclass
class Variable:
    name: str
    vr: int
    causality: str
    kind: str  # Real, Integer, Boolean, String, Enumeration
    depends_on: set[str] | None = None  # inputs an output depends on (None: all)


@dataclass
class ModelDescription:
    identifier: str
    guid: str
    variables: dict[str, Variable] = field(default_factory=dict)

    def outputs(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "output" and v.kind == "Real"]

    def feeds(self, input_name: str, output_name: str) -> bool:
        deps = self.variables[output_name].depends_on
        return deps is None or input_name in deps


def read_model_description(xml: bytes) -> ModelDescription:
    root = ET.fromstring(xml)
    md = ModelDescription(root.find("CoSimulation").get("modelIdentifier"), root.get("guid"))
    scalars = root.find("ModelVariables").findall("ScalarVariable")
    for sv in scalars:
        kind = next(iter(sv)).tag
        md.variables[sv.get("name")] = Variable(sv.get("name"), int(sv.get("valueReference")),
                                                sv.get("causality", "local"), kind)
    outputs = root.find("ModelStructure").find("Outputs")
    for unknown in outputs.findall("Unknown") if outputs is not None else []:
        var = scalars[int(unknown.get("index")) - 1]
        deps = unknown.get("dependencies")
        md.variables[var.get("name")].depends_on = (
            None if deps is None else {scalars[int(i) - 1].get("name") for i in deps.split()})
    return md


@dataclass
class Component:
    name: str
    identifier: str
    parameters: list[tuple[str, str, str]]  # (name, SSP type, value text)


def read_ssd(xml: bytes) -> tuple[list[Component], list[tuple[str, str, str, str]]]:
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    root = ET.fromstring(xml)
    components = []
    for c in root.iter(f"{{{ns['ssd']}}}Component"):
        params = [(p.get("name"), next(iter(p)).tag.split("}")[1], next(iter(p)).get("value"))
                  for p in c.iter(f"{{{ns['ssv']}}}Parameter")]
        components.append(Component(c.get("name"), PurePosixPath(c.get("source")).stem, params))
    connections = [(k.get("startElement"), k.get("startConnector"), k.get("endElement"), k.get("endConnector"))
                   for k in root.iter(f"{{{ns['ssd']}}}Connection")]
    return components, connections


def real_bits(x: float) -> str:
    return struct.pack(">d", x).hex()


def write_plan(components, connections, mds, fmu_lines, steps: int) -> tuple[str, list[str]]:
    """The harness plan: instances in the master's evaluation order over direct feedthrough."""
    names = [c.name for c in components]
    comp = {c.name: c for c in components}
    md_of = {c.name: mds[c.identifier] for c in components}
    fed = {(a, o) for a, o, _, _ in connections}  # outputs that feed another instance
    edges = set()
    for a, o, b, i in connections:
        if any(md_of[b].feeds(i, out.name) for out in md_of[b].outputs() if (b, out.name) in fed):
            edges.add((a, b))
    order, left = [], list(names)
    while left:
        ready = [n for n in left if not any((a, n) in edges for a in left if a != n)]
        assert ready, f"algebraic loop among {left}"
        order.append(ready[0])
        left.remove(ready[0])
    rank = {n: k for k, n in enumerate(order)}
    lines = list(fmu_lines)
    lines += [f"instance\t{n}\t{comp[n].identifier}" for n in order]
    for n in order:
        md = md_of[n]
        for pname, kind, text in comp[n].parameters:
            vr = md.variables[pname].vr
            if kind == "Real":
                value = real_bits(float(text))
            elif kind == "Boolean":
                value = "1" if text == "true" else "0"
            else:
                value = text
            lines.append(f"{kind.lower() if kind != 'Enumeration' else 'integer'}\t{n}\t{vr}\t{value}")
        lines += [f"output\t{n}\t{v.vr}" for v in md.outputs()]
    for a, o, b, i in connections:
        late = rank[a] >= rank[b]
        lines.append(f"link\t{a}\t{md_of[a].variables[o].vr}\t{b}\t{md_of[b].variables[i].vr}\t"
                     f"{'late' if late else 'early'}")
    refresh = {b for a, o, b, i in connections if rank[a] >= rank[b]
               and any(md_of[b].feeds(i, out.name) for out in md_of[b].outputs())}
    lines += [f"refresh\t{n}" for n in order if n in refresh]
    lines.append(f"run\t{real_bits(DT)}\t{steps}")
    return "\n".join(lines) + "\n", order


DT = 1.0 / 1024.0


def read_bits_csv(path: Path) -> np.ndarray:
    rows = [[struct.unpack(">d", bytes.fromhex(x))[0] for x in row]
            for row in csv.reader(path.read_text().splitlines()) if row]
    return np.array(rows)


@dataclass
class Runs:
    columns: list[str]  # "instance.variable" after the time column
    identifier_of: dict[str, str]  # instance -> model identifier
    linux: dict[str, np.ndarray]  # "shipped" / "probe" -> rows (time first)
    wine: dict[str, np.ndarray]
    wine_logs: dict[str, str]
    linux_logs: dict[str, str]
    guid: dict[str, str]


@pytest.fixture(scope="module")
def runs(win64_dist, chroot, tmp_path_factory) -> Runs:
    base = tmp_path_factory.mktemp("windows")
    host_dir = base / "marths wine test"
    host_dir.mkdir()
    with zipfile.ZipFile(win64_dist / "benchmark.ssp") as z:
        components, connections = read_ssd(z.read("SystemStructure.ssd"))
        fmu_bytes = {ident: z.read(f"resources/{ident}.fmu") for ident in {c.identifier for c in components}}
    mds = {}
    for ident, data in fmu_bytes.items():
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            z.extractall(host_dir / ident)
            mds[ident] = read_model_description(z.read("modelDescription.xml"))
    # The probe: the structure FMU with every acceleration of its shipped El Centro record doubled.
    probe = "marths_structure_probe"
    shutil.copytree(host_dir / "marths_structure", host_dir / probe)
    record = host_dir / probe / "resources" / "ground_motions" / RECORD_FILE
    text = record.read_text().splitlines()
    doubled = [text[0]] + [f"{t},{2.0 * float(a)!r}" for t, a in (line.split(",") for line in text[1:] if line)]
    record.write_text("\n".join(doubled) + "\n")
    motion_s = next(float(t) for t, a in (line.split(",") for line in text[1:] if line) if float(a) != 0.0)
    steps = int(round((motion_s + RUN_AFTER_MOTION_S) / DT))

    def fmu_lines(platform: str, structure_folder: str) -> list[str]:
        lines = []
        for ident in sorted(fmu_bytes):
            folder = structure_folder if ident == "marths_structure" else ident
            if platform == "linux64":
                lib = str(host_dir / folder / "binaries" / "linux64" / f"{ident}.so")
                uri = (host_dir / folder / "resources").as_uri()
            else:
                lib = str(WINE_DIR / folder / "binaries" / "win64" / f"{ident}.dll")
                uri = (WINE_DIR / folder / "resources").as_uri()
            lines.append(f"fmu\t{ident}\t{lib}\t{mds[ident].guid}\t{uri}")
        return lines

    order = None
    for platform in ("linux64", "win64"):
        for case, folder in (("shipped", "marths_structure"), ("probe", probe)):
            plan, order = write_plan(components, connections, mds, fmu_lines(platform, folder), steps)
            (host_dir / f"plan-{platform}-{case}.txt").write_text(plan)
    shutil.copy(HARNESS_C, host_dir / "cosim_harness.c")
    cc = shutil.which("cc")
    assert cc, "no C compiler (cc) on PATH: the Linux harness cannot be built"
    subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(host_dir / "cosim_harness"),
                    str(host_dir / "cosim_harness.c"), "-ldl"], check=True, capture_output=True, text=True)
    linux, linux_logs = {}, {}
    for case in ("shipped", "probe"):
        proc = subprocess.run([str(host_dir / "cosim_harness"), str(host_dir / f"plan-linux64-{case}.txt"),
                               str(host_dir / f"out-linux64-{case}.csv")], capture_output=True, text=True,
                              timeout=WINE_TIMEOUT_S)
        assert proc.returncode == 0, f"linux64 harness ({case}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        linux[case] = read_bits_csv(host_dir / f"out-linux64-{case}.csv")
        linux_logs[case] = proc.stdout
    script = (
        'set -e; cd "$0"; '
        "x86_64-w64-mingw32-gcc-posix -std=c99 -O2 -Wall -Wextra -Werror -static-libgcc "
        "-o cosim_harness.exe cosim_harness.c; "
        "for case in shipped probe; do "
        f'  wine "{WINE_DIR}\\cosim_harness.exe" "{WINE_DIR}\\plan-win64-$case.txt" '
        f'"{WINE_DIR}\\out-win64-$case.csv" >"log-win64-$case.txt" 2>"err-win64-$case.txt" '
        '  || { echo "harness under wine failed ($case):"; tail -n 50 "log-win64-$case.txt" "err-win64-$case.txt"; '
        "exit 1; }; "
        "done")
    in_chroot(["sh", "-c", script, WINE_DIR_IN_CHROOT], [(host_dir, WINE_DIR_IN_CHROOT)])
    wine = {case: read_bits_csv(host_dir / f"out-win64-{case}.csv") for case in ("shipped", "probe")}
    wine_logs = {case: (host_dir / f"log-win64-{case}.txt").read_text() for case in ("shipped", "probe")}
    columns = [f"{n}.{v.name}" for n in order for v in mds[{c.name: c for c in components}[n].identifier].outputs()]
    return Runs(columns, {c.name: c.identifier for c in components}, linux, wine, wine_logs, linux_logs,
                {ident: md.guid for ident, md in mds.items()})


def relative_differences(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per column: max |a - b| / max |b| (0 where both are zero throughout)."""
    scale = np.abs(b).max(axis=0)
    diff = np.abs(a - b).max(axis=0)
    return np.divide(diff, scale, out=np.where(diff > 0, np.inf, 0.0), where=scale > 0)


@pytest.mark.parametrize("case", ("shipped", "probe"))
def test_wine_run_equals_linux64_within_tolerance(runs, case):
    w, l = runs.wine[case], runs.linux[case]
    assert w.shape == l.shape, f"{case}: wine gave {w.shape} values, linux64 {l.shape}"
    assert w.shape[1] == len(runs.columns) + 1
    assert np.array_equal(w[:, 0], l[:, 0]), "the communication points differ"
    assert np.isfinite(w).all() and np.isfinite(l).all()
    rel = relative_differences(w[:, 1:], l[:, 1:])
    per_fmu = {}
    for col, r in zip(runs.columns, rel):
        ident = runs.identifier_of[col.split(".")[0]]
        per_fmu[ident] = max(per_fmu.get(ident, 0.0), r)
    print(f"\nwine (win64) vs linux64, {case}, {l.shape[0]} points, max |w - l| / max |l| per FMU: "
          + ", ".join(f"{k} {v:.3g}" for k, v in sorted(per_fmu.items())))
    worst = [(c, r) for c, r in zip(runs.columns, rel) if not r <= WINE_VS_LINUX_RTOL]
    assert not worst, f"{case}: outputs differ beyond {WINE_VS_LINUX_RTOL}: {worst}"
    assert set(per_fmu) == set(FMU_IDS), per_fmu
    # The comparison is not of signals that stay at zero: every FMU has an output that moves.
    for ident in FMU_IDS:
        moving = [c for c in runs.columns if runs.identifier_of[c.split(".")[0]] == ident
                  and np.abs(l[:, 1 + runs.columns.index(c)]).max() > 0]
        assert moving, f"{ident}: every output is zero throughout the run"


def test_the_structure_under_wine_reads_its_records_from_resources(runs):
    for instance in ("ns", "ref"):
        ag = 1 + runs.columns.index(f"{instance}.ag_applied")
        for platform, data in (("win64", runs.wine), ("linux64", runs.linux)):
            shipped, probe = data["shipped"][:, ag], data["probe"][:, ag]
            assert np.abs(shipped).max() > 0, "El Centro does not move within the run"
            assert np.array_equal(probe, 2.0 * shipped), \
                f"{platform} {instance}: the probe's doubled record is not what the FMU applied"
        x = 1 + runs.columns.index(f"{instance}.x")
        shipped, probe = runs.wine["shipped"][:, x], runs.wine["probe"][:, x]
        change = np.abs(probe - shipped).max() / np.abs(shipped).max()
        assert change > PROBE_MIN_RELATIVE_CHANGE, f"{instance}.x changed by only {change:.3g} with the probe"
    # The FMU logs the path it decoded from the percent-encoded URI: a Windows path on drive C:.
    for case, folder in (("shipped", "marths_structure"), ("probe", "marths_structure_probe")):
        expected = (f"fmi2Instantiate: marths_structure {runs.guid['marths_structure']}, "
                    f"resources: {WINE_DIR / folder / 'resources'}")
        for instance in ("ns", "ref"):
            logged = [line for line in runs.wine_logs[case].splitlines()
                      if line.startswith(f"LOG {instance} fmi2OK logEvents fmi2Instantiate:")]
            assert logged == [f"LOG {instance} fmi2OK logEvents {expected}"], (case, instance, logged)


def test_no_fmu_logged_a_warning_under_wine(runs):
    for case, log in runs.wine_logs.items():
        lines = [line for line in log.splitlines() if line.startswith("LOG ")]
        assert lines, f"{case}: the FMUs logged nothing (logging was on)"
        bad = [line for line in lines if line.split(" ", 3)[2] != "fmi2OK"]
        assert not bad, f"{case}: {bad[:5]}"


# --------------------------------------------------------------------------- a rig's generated FMUs
RIG = "three"
RIG_RUN_S = 6.5  # Kobe is at rest for its first 5 s


@pytest.fixture(scope="module")
def rig_wine(win64_dist, chroot, marths_bin, tmp_path_factory) -> dict:
    """`marths design --plant data/rigs/three.toml --out DIR` (whose FMUs take the win64 DLLs built beside
    the linux64 libraries), and its tracking system run through the harness on linux64 and under wine."""
    base = tmp_path_factory.mktemp("rig_windows")
    out = base / "design"
    proc = subprocess.run([str(marths_bin), "design", "--plant", str(REPO / "data" / "rigs" / f"{RIG}.toml"),
                           "--out", str(out)], capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    host_dir = base / "marths wine test"
    host_dir.mkdir()
    with zipfile.ZipFile(out / "tracking.ssp") as z:
        components, connections = read_ssd(z.read("SystemStructure.ssd"))
        stems = {c.identifier for c in components}  # the archive names (<rig>_controller, ...)
        fmu_bytes = {stem: z.read(f"resources/{stem}.fmu") for stem in stems}
    mds, binaries = {}, {}
    for stem, data in fmu_bytes.items():
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            z.extractall(host_dir / stem)
            mds[stem] = read_model_description(z.read("modelDescription.xml"))
            binaries[stem] = sorted(n for n in z.namelist() if n.startswith("binaries/") and not n.endswith("/"))

    def fmu_lines(platform: str) -> list[str]:
        lines = []
        for stem in sorted(fmu_bytes):
            ident = mds[stem].identifier
            if platform == "linux64":
                lib = str(host_dir / stem / "binaries" / "linux64" / f"{ident}.so")
                uri = (host_dir / stem / "resources").as_uri()
            else:
                lib = str(WINE_DIR / stem / "binaries" / "win64" / f"{ident}.dll")
                uri = (WINE_DIR / stem / "resources").as_uri()
            lines.append(f"fmu\t{stem}\t{lib}\t{mds[stem].guid}\t{uri}")
        return lines

    steps = int(round(RIG_RUN_S / DT))
    order = None
    for platform in ("linux64", "win64"):
        plan, order = write_plan(components, connections, mds, fmu_lines(platform), steps)
        (host_dir / f"plan-{platform}.txt").write_text(plan)
    shutil.copy(HARNESS_C, host_dir / "cosim_harness.c")
    cc = shutil.which("cc")
    assert cc, "no C compiler (cc) on PATH: the Linux harness cannot be built"
    subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(host_dir / "cosim_harness"),
                    str(host_dir / "cosim_harness.c"), "-ldl"], check=True, capture_output=True, text=True)
    proc = subprocess.run([str(host_dir / "cosim_harness"), str(host_dir / "plan-linux64.txt"),
                           str(host_dir / "out-linux64.csv")], capture_output=True, text=True, timeout=WINE_TIMEOUT_S)
    assert proc.returncode == 0, f"linux64 harness:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    script = (
        'set -e; cd "$0"; '
        "x86_64-w64-mingw32-gcc-posix -std=c99 -O2 -Wall -Wextra -Werror -static-libgcc "
        "-o cosim_harness.exe cosim_harness.c; "
        f'wine "{WINE_DIR}\\cosim_harness.exe" "{WINE_DIR}\\plan-win64.txt" "{WINE_DIR}\\out-win64.csv" '
        '>log-win64.txt 2>err-win64.txt || { tail -n 50 log-win64.txt err-win64.txt; exit 1; }')
    in_chroot(["sh", "-c", script, WINE_DIR_IN_CHROOT], [(host_dir, WINE_DIR_IN_CHROOT)])
    by_name = {c.name: c.identifier for c in components}
    columns = [f"{n}.{v.name}" for n in order for v in mds[by_name[n]].outputs()]
    return dict(binaries=binaries, mds=mds, columns=columns, linux=read_bits_csv(host_dir / "out-linux64.csv"),
                wine=read_bits_csv(host_dir / "out-win64.csv"), wine_log=(host_dir / "log-win64.txt").read_text())


def test_a_rigs_generated_fmus_have_win64_binaries_that_run_like_linux64(rig_wine):
    for stem, names in rig_wine["binaries"].items():
        ident = rig_wine["mds"][stem].identifier
        assert names == [f"binaries/linux64/{ident}.so", f"binaries/win64/{ident}.dll"], (stem, names)
    w, l = rig_wine["wine"], rig_wine["linux"]
    assert w.shape == l.shape and w.shape[1] == len(rig_wine["columns"]) + 1
    assert np.isfinite(w).all() and np.isfinite(l).all()
    rel = relative_differences(w[:, 1:], l[:, 1:])
    worst = [(c, r) for c, r in zip(rig_wine["columns"], rel) if not r <= WINE_VS_LINUX_RTOL]
    assert not worst, f"outputs differ beyond {WINE_VS_LINUX_RTOL}: {worst}"
    moving = [c for k, c in enumerate(rig_wine["columns"]) if np.abs(l[:, 1 + k]).max() > 0]
    assert {c.split(".")[0] for c in moving} == {"target", "controller", "plant"}, moving
    bad = [line for line in rig_wine["wine_log"].splitlines() if line.startswith("LOG ")
           and line.split(" ", 3)[2] != "fmi2OK"]
    assert not bad, bad[:5]
