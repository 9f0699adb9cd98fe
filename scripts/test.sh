#!/usr/bin/env bash
# Runs every test: the Rust workspace (unit and integration tests) and the Python suite that checks
# the Rust results against independent computations (scipy, python-control, fmpy).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export CARGO_TERM_COLOR=never
# Gates: the tree is in rustfmt's default style and clippy-clean (warnings are errors).
cargo fmt --all --check
cargo clippy --release --workspace --all-targets --locked -- -D warnings
cargo build --release --workspace --locked
# The FMUs' win64 DLLs, built twice to check that the bytes are the same, and the fmi2 unit tests
# under wine (scripts/win64/build.sh; where this machine cannot host its build chroot, it prints
# why and builds none).
bash scripts/win64/build.sh --if-possible --check-reproducible --fmi2-tests-under-wine
./target/release/marths package --out dist
# Tests run in release mode: they reuse the release build above instead of compiling every
# dependency a second time, and the simulations in them run at full speed.
cargo test --release --workspace --locked
# The Slurm workflow on a real one-node Slurm (installs slurm-wlm and munge; skipped, saying why,
# where Slurm cannot run).
MARTHS_BIN="$PWD/target/release/marths" MARTHS_DIST="$PWD/dist" bash scripts/slurm/test-slurm.sh
MARTHS_BIN="$PWD/target/release/marths" MARTHS_DIST="$PWD/dist" .venv/bin/python -m pytest tests/python -q -rs
