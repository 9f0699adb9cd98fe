"""Shared fixtures for the Python test suite.

* ``oracle``      - the independent Python design (tests/python/oracle_design.py), computed once.
* ``marths_bin``  - path of the Rust CLI: $MARTHS_BIN, default <repo>/target/release/marths.
                    A missing binary is a test FAILURE (not a skip), with instructions.
* ``rust_design`` - the JSON written by ``marths design --json PATH``, run once per session.
* ``dist``        - folder of the FMUs: $MARTHS_DIST, default <repo>/dist. Missing FMUs are a test
                    FAILURE (not a skip), with instructions (used by test_fmus.py).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(HERE))
# The tool package scripts/marths_peers (the SSP-driven Python master the tests use as the
# independent master): the tests import it, it imports nothing of the tests.
sys.path.insert(0, str(REPO / "scripts"))

import oracle_design  # noqa: E402

DESIGN_TIMEOUT_S = 600


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def constants() -> dict:
    return oracle_design.load_constants()


@pytest.fixture(scope="session")
def oracle(constants) -> dict:
    return oracle_design.design(constants)


@pytest.fixture(scope="session")
def marths_bin() -> Path:
    path = Path(os.environ.get("MARTHS_BIN", REPO / "target" / "release" / "marths"))
    if not path.is_file() or not os.access(path, os.X_OK):
        pytest.fail(
            f"Rust CLI not found or not executable at {path}. Build it with "
            f"`cargo build --release` in {REPO} or point MARTHS_BIN at the binary. "
            "(The Rust-vs-oracle tests fail rather than skip when the binary is missing.)",
            pytrace=False,
        )
    return path


@pytest.fixture(scope="session")
def rust_design(marths_bin, tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("marths_design") / "design.json"
    cmd = [str(marths_bin), "design", "--json", str(out)]
    try:
        proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=DESIGN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f"`{' '.join(cmd)}` did not finish within {DESIGN_TIMEOUT_S} s", pytrace=False)
    if proc.returncode != 0:
        pytest.fail(
            f"`{' '.join(cmd)}` exited with {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}",
            pytrace=False,
        )
    if not out.is_file():
        pytest.fail(f"`{' '.join(cmd)}` succeeded but wrote no file at {out}", pytrace=False)
    with open(out) as f:
        try:
            return json.load(f)
        except json.JSONDecodeError as exc:
            pytest.fail(f"{out} is not valid JSON: {exc}", pytrace=False)


# --------------------------------------------------------------------------- FMUs (tests/python/test_fmus.py)
FMU_IDENTIFIERS = ("marths_controller", "marths_plant", "marths_structure")


@pytest.fixture(scope="session")
def dist() -> Path:
    """Folder with the three FMUs: $MARTHS_DIST, default <repo>/dist. Missing FMUs are a FAILURE (not a skip)."""
    folder = Path(os.environ.get("MARTHS_DIST", REPO / "dist"))
    missing = [f"{name}.fmu" for name in FMU_IDENTIFIERS if not (folder / f"{name}.fmu").is_file()]
    if missing:
        pytest.fail(
            f"FMUs missing in {folder}: {', '.join(missing)}. Build them with "
            f"`cd {REPO} && cargo build --release --workspace && ./target/release/marths package --out dist` "
            "or point MARTHS_DIST at the folder that holds them. "
            "(The FMU tests fail rather than skip when the FMUs are missing.)",
            pytrace=False,
        )
    return folder
