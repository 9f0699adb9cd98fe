#!/usr/bin/env bash
# The main job: set up, build, and run the RCHP design for the benchmark (report + figures in results/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked
mkdir -p results/design
./target/release/marths design --json results/design/design.json --figures results/design
