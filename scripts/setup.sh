#!/usr/bin/env bash
# Installs what marths needs on a fresh Debian machine (idempotent; quick when all is present):
# system packages (libclang for the fmi crate's bindgen, a TrueType font for the figures) and the
# Python virtual environment with fmpy, scipy and python-control used by the tests.
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
for pkg in libclang-dev fonts-dejavu-core python3-venv valgrind; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: missing Debian packages ${need[*]}; run as root or install them: apt-get install -y ${need[*]}" >&2
    exit 1
  fi
  echo "setup: installing ${need[*]}"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
fi

if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import fmpy, scipy, control, pytest, fmu_manipulation_toolbox" 2>/dev/null; then
  echo "setup: creating the Python environment in .venv"
  python3 -m venv .venv
  .venv/bin/pip install -q --disable-pip-version-check -r tests/python/requirements.txt
fi
