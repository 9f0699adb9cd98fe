#!/usr/bin/env bash
# The main job: set up, build and package the FMUs, then run a full virtual RTHS of the benchmark
# (El Centro x 0.4, nominal plant, sensor noise) with the RCHP controller. Prints J1-J10 and writes
# results/el-centro-rchp/{results.csv, metrics.json, actuator_tracking.png, synchronisation_subspace.png}.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --workspace --locked
./target/release/marths package --out dist
./target/release/marths run --controller rchp --record el-centro --out results/el-centro-rchp "$@"
