#!/usr/bin/env bash
# Installs what marths needs on a fresh Debian machine (idempotent; quick when all is present):
# system packages (libclang for the fmi crate's bindgen, a TrueType font for the figures, oneTBB for
# the Ecos binary) and the Python virtual environment with fmpy, scipy and python-control used by the
# tests, and the third-party co-simulation tools of tests/python/test_third_party.py (libcosimpy,
# ecospy, fmu-manipulation-toolbox, pyssp-standard), and openseespy for the OpenSees example.
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
for pkg in libclang-dev fonts-dejavu-core python3-venv valgrind libtbb12; do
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

# openseespy (tests/python/test_opensees.py) is checked by finding its Linux wheel, not by importing
# it: the wheel's libblas.so.3 is in its own lib/ folder, which examples/opensees/frame.py loads.
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import fmpy, scipy, control, pytest, libcosimpy, ecospy, fmu_manipulation_toolbox, pyssp_standard, importlib.util as u; assert u.find_spec('openseespylinux')" 2>/dev/null; then
  echo "setup: creating the Python environment in .venv"
  python3 -m venv .venv
  .venv/bin/pip install -q --disable-pip-version-check -r tests/python/requirements.txt
fi
# The ecospy wheel ships its command-line tools without the execute bit.
ecos_bin="$(.venv/bin/python -c 'import ecospy, pathlib; print(pathlib.Path(ecospy.__file__).parent / "binaries")')"
for tool in ecos proxyfmu; do
  [ -x "$ecos_bin/$tool" ] || chmod +x "$ecos_bin/$tool"
done
