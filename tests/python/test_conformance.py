"""FMI 2.0 conformance of the three FMUs at their C interface: calls that are not allowed, bad arguments, bad
values, bad times - each must return fmi2Error (or fmi2Discard) with a message through the logger, never
fmi2OK, never crash or hang, and a valid sequence must work afterwards (fmi2Reset on the same instance and a
fresh instance).

The calls are made by tests/python/conformance_lib.py (ctypes on the FMU's shared library, a real
fmi2CallbackFunctions struct, fmpy's variadic logger proxy), one child process per FMU, so that a segfault is
counted as a crash of the call in progress instead of killing pytest, and a call that does not return within
HANG_S seconds is counted as a hang. The counts (calls tried, errors returned, crashes, hangs, failures) are
written as JSON to $MARTHS_CONFORMANCE_REPORT (default <repo>/results/conformance.json) and printed.

The per-parameter extreme-value cases (1e308, -1e308, 5e-324 for Real parameters) try a representative
sample in CI; MARTHS_CONFORMANCE_EXTREME=all tries every Real parameter (see docs/reliability.md).

Run: cd <repo> && MARTHS_DIST=$PWD/dist .venv/bin/python -m pytest tests/python/test_conformance.py -q -s
"""
from __future__ import annotations

import json
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import conformance_lib as cl

REPO = Path(__file__).resolve().parents[2]
KINDS = ("controller", "plant", "structure")
# Each FMU is run with another one loaded beside it (foreign components and FMU states).
OTHER = {"controller": "plant", "plant": "structure", "structure": "controller"}
HANG_S = 2.0  # a call that does not return within this time is a hang (the slowest valid call takes ~50 ms)
BUDGET_S = 60.0  # the whole suite, in CI

# Known bugs outside the export layer (docs/reliability.md, "Bugs found"). strict: once fixed, the test
# XPASSes and fails, so that the marker is removed.
# Known defects, as (what, kind) -> reason: each marks that case strict-xfail until fixed. BUG-1
# (hangs on extreme parameters), BUG-2 (silent NaN) and BUG-3 (panic on a tiny integration step)
# were fixed by range checks and bounded decompositions; none is open.
KNOWN: dict = {}


def known(what: str, kind: str):
    reason = KNOWN.get((what, kind))
    return pytest.param(kind, marks=pytest.mark.xfail(reason=reason, strict=True)) if reason else kind


@pytest.fixture(scope="module")
def conformance(dist, tmp_path_factory):
    """Runs the suite for the three FMUs (in parallel), writes and prints the report."""
    work = tmp_path_factory.mktemp("conformance")
    extreme = os.environ.get("MARTHS_CONFORMANCE_EXTREME", "sample")
    t0 = time.monotonic()

    def one(kind):
        return cl.run_suite(kind, Path(dist) / f"marths_{kind}.fmu", Path(dist) / f"marths_{OTHER[kind]}.fmu",
                            work / f"{kind}.jsonl", hang_s=HANG_S, extreme=extreme)

    with ThreadPoolExecutor(max_workers=len(KINDS)) as pool:
        summaries = dict(zip(KINDS, pool.map(one, KINDS)))
    elapsed = time.monotonic() - t0
    total = {k: sum(s[k] for s in summaries.values()) for k in
             ("calls_tried", "errors_returned", "invalid_calls", "invalid_calls_rejected", "benign_calls",
              "benign_calls_ok", "other_calls", "checks", "recoveries", "recoveries_ok", "crashes", "hangs")}
    total["failures"] = sum(len(s["failures"]) for s in summaries.values())
    report = dict(total=total, elapsed_s=round(elapsed, 2), extreme=extreme, hang_s=HANG_S,
                  fmus={k: {kk: v for kk, v in s.items() if kk != "stderr_tail"} for k, s in summaries.items()})
    path = Path(os.environ.get("MARTHS_CONFORMANCE_REPORT", REPO / "results" / "conformance.json"))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=1))
    print(f"\nFMI conformance ({elapsed:.1f} s, report {path}):")
    for k, s in summaries.items():
        print(f"  {k:10s} calls {s['calls_tried']:5d}  errors returned {s['errors_returned']:4d}  "
              f"invalid calls rejected {s['invalid_calls_rejected']}/{s['invalid_calls']}  "
              f"benign ok {s['benign_calls_ok']}/{s['benign_calls']}  crashes {s['crashes']}  hangs {s['hangs']}  "
              f"failures {len(s['failures'])}")
    print(f"  {'total':10s} calls {total['calls_tried']:5d}  errors returned {total['errors_returned']:4d}  "
          f"crashes {total['crashes']}  hangs {total['hangs']}  failures {total['failures']}")
    report["stderr"] = {k: s["stderr_tail"] for k, s in summaries.items()}
    report["path"] = path
    return report


def static(failures):
    return [f for f in failures if not f["case"].startswith("extreme:")]


def extreme(failures):
    return [f for f in failures if f["case"].startswith("extreme:")]


def show(items, n=12):
    return "\n".join(f"  [{f['case']}] {f['call']}: {f['why']}" for f in items[:n]) + (
        f"\n  ... and {len(items) - n} more" if len(items) > n else "")


@pytest.mark.parametrize("kind", KINDS)
def test_no_crash(conformance, kind):
    s = conformance["fmus"][kind]
    crashes = [i for i in s["incidents"] if i["kind"] != "hang"]
    assert not crashes, f"{kind}: {crashes}\nstderr:\n{conformance['stderr'][kind]}"


@pytest.mark.parametrize("kind", KINDS)
def test_every_case_ran(conformance, kind):
    s = conformance["fmus"][kind]
    missing = [c for c in cl.Harness.STATIC_CASES if c not in s["cases"]]
    assert not missing, f"{kind}: cases that did not finish: {missing} (incidents {s['incidents']})"


@pytest.mark.parametrize("kind", KINDS)
def test_invalid_calls_return_error_with_a_message(conformance, kind):
    """Wrong states, NULL/foreign pointers, unknown value references, NaN/inf, out-of-range parameters, wrong
    communication points and step sizes, bad fmi2Instantiate arguments, foreign and corrupt FMU states."""
    s = conformance["fmus"][kind]
    bad = [f for f in static(s["failures"]) if not f["call"].startswith(("recovery", "case ran"))]
    assert s["invalid_calls"] > 300, s["invalid_calls"]
    assert not bad, f"{kind}: {len(bad)} calls not handled as required:\n{show(bad)}"


@pytest.mark.parametrize("kind", KINDS)
def test_valid_sequence_works_after_every_case(conformance, kind):
    s = conformance["fmus"][kind]
    bad = [f for f in static(s["failures"]) if f["call"].startswith(("recovery", "case ran"))]
    assert s["recoveries"] >= len(cl.Harness.STATIC_CASES)
    assert not bad, f"{kind}:\n{show(bad)}"


@pytest.mark.parametrize("kind", [known("hang", k) for k in KINDS])
def test_extreme_parameters_never_hang(conformance, kind):
    s = conformance["fmus"][kind]
    hangs = [i for i in s["incidents"] if i["kind"] == "hang"]
    assert not hangs, f"{kind}: calls that did not return within {HANG_S} s:\n" + "\n".join(
        f"  [{h['case']}] {h['call']}" for h in hangs)


@pytest.mark.parametrize("kind", [known("extreme", k) for k in KINDS])
def test_extreme_parameters_are_rejected_or_give_finite_outputs(conformance, kind):
    """1e308, -1e308, 5e-324 for Real parameters: rejected (fmi2Error with a message) or accepted with finite
    outputs - never silent NaN outputs, never a panic (fmi2Fatal)."""
    bad = extreme(conformance["fmus"][kind]["failures"])
    assert not bad, f"{kind}:\n{show(bad)}"


def test_all_34_functions_in_every_state_where_they_are_not_allowed(conformance):
    expected = {f"{fn} in {st}" for fn in cl.FMI2_FUNCTIONS if fn in cl.ALLOWED for st in cl.STATES
                if st not in cl.ALLOWED[fn]}
    assert len(expected) == 92, len(expected)  # 16 + 13 + 10 + 15 + 16 + 22 (see conformance_lib.ALLOWED)
    for kind in KINDS:
        s = conformance["fmus"][kind]
        missing = sorted(expected - set(s["wrong_state_calls_rejected"]))
        assert not missing, f"{kind}: not rejected as required: {missing}"
        # fmi2GetTypesPlatform and fmi2GetVersion take no component: checked once per FMU (case other_functions)
        never = set(cl.FMI2_FUNCTIONS) - set(s["functions_called"]) - {"fmi2GetTypesPlatform", "fmi2GetVersion"}
        assert not never, f"{kind}: never called {never}"


def test_report_and_budget(conformance):
    path = conformance["path"]
    data = json.loads(Path(path).read_text())
    t = data["total"]
    assert t["calls_tried"] == sum(f["calls_tried"] for f in data["fmus"].values())
    assert t["crashes"] == 0
    assert conformance["elapsed_s"] < BUDGET_S, f"the suite took {conformance['elapsed_s']} s (budget {BUDGET_S} s)"


# --------------------------------------------------------------------------- memcheck of the master (CI)
MEMCHECK_TIMEOUT_S = 180  # the master case takes ~15 s under valgrind here


def test_master_under_valgrind_has_no_invalid_access_or_leak(dist, tmp_path):
    """scripts/memcheck.sh master: `marths run --duration 0.2` under valgrind memcheck; no invalid access and no
    definite leak per instance or call in our code (the one-time static data lost when the FMU libraries are
    unloaded is reported, see docs/reliability.md)."""
    import shutil
    import subprocess

    if shutil.which("valgrind") is None:
        pytest.skip("valgrind is not installed (apt-get install -y valgrind); scripts/memcheck.sh needs it")
    marths = Path(os.environ.get("MARTHS_BIN", REPO / "target" / "release" / "marths"))
    env = dict(os.environ, MEMCHECK_OUT=str(tmp_path), MARTHS_DIST=str(dist), MARTHS_BIN=str(marths))
    t0 = time.monotonic()
    proc = subprocess.run(["bash", str(REPO / "scripts" / "memcheck.sh"), "master"], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=MEMCHECK_TIMEOUT_S)
    print(f"\nmemcheck (master): {time.monotonic() - t0:.1f} s\n{proc.stdout[-1500:]}")
    report = json.loads((tmp_path / "memcheck.json").read_text()) if (tmp_path / "memcheck.json").exists() else {}
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    m = report["master"]
    assert m["invalid_access_ours"] == 0 and m["definitely_lost_ours"] == 0, m
