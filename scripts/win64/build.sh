#!/usr/bin/env bash
# Builds the win64 binaries of the FMUs (marths_controller.dll, marths_plant.dll,
# marths_structure.dll, and the generic rig FMUs' marths_rig_controller.dll, marths_rig_plant.dll,
# marths_rig_target.dll) into target/x86_64-pc-windows-gnu/release/, where `marths package` and
# `marths design --plant RIG.toml --out DIR` take them (docs/platforms.md).
#
#   bash scripts/win64/build.sh [--if-possible] [--check-reproducible] [--fmi2-tests-under-wine]
#
# Two routes, the first that this machine has:
#   toolchain  a Rust toolchain with the x86_64-pc-windows-gnu standard library (rustup target add
#              x86_64-pc-windows-gnu) and the MinGW-w64 linker x86_64-w64-mingw32-gcc on PATH;
#   chroot     otherwise, the Debian sid chroot of scripts/win64/chroot.sh (created once, then
#              reused): Debian's rustc with std built from source (-Zbuild-std).
# MARTHS_WIN64_ROUTE=toolchain|chroot chooses one. Both link with --no-insert-timestamp and map
# source paths to fixed names, so a build's bytes depend on the source and the toolchain only.
#
#   --if-possible         where neither route works (the chroot needs root, mount namespaces and
#                         10 GB free to be created), print why and exit 0 instead of failing
#   --check-reproducible  build a second time from an empty target folder and require the same
#                         bytes (prints the sha256 of both builds)
#   --fmi2-tests-under-wine  also build the unit tests of crates/fmi2 (the resource-URI decoding
#                         among them) for Windows and run them under the chroot's wine
set -euo pipefail
cd "$(dirname "$0")/../.."
REPO="$PWD"
TARGET=x86_64-pc-windows-gnu
OUT="$REPO/target/$TARGET/release"
CRATES=(-p marths-controller-fmu -p marths-plant-fmu -p marths-structure-fmu
  -p marths-rig-controller-fmu -p marths-rig-plant-fmu -p marths-rig-target-fmu)
DLLS=(marths_controller.dll marths_plant.dll marths_structure.dll
  marths_rig_controller.dll marths_rig_plant.dll marths_rig_target.dll)

if_possible=false
reproducible=false
fmi2_tests=false
for arg in "$@"; do
  case "$arg" in
    --if-possible) if_possible=true ;;
    --check-reproducible) reproducible=true ;;
    --fmi2-tests-under-wine) fmi2_tests=true ;;
    *)
      awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0" >&2
      exit 2
      ;;
  esac
done

say() { echo "win64 build: $*" >&2; }

# Flags of the Windows target, for the same bytes from the same source: no link timestamp in the
# PE header; no COFF symbol table (strip=symbols, where the profile strips debug information only:
# the table names the temporary folders, of random names, where rustc writes import libraries;
# the DLLs' exports are kept); source paths as fixed names.
target_rustflags() {
  local cargo_home="$1" source_dir="$2"
  echo "-C link-arg=-Wl,--no-insert-timestamp -C strip=symbols --remap-path-prefix=$source_dir=/marths --remap-path-prefix=$cargo_home=/cargo"
}

toolchain_has_target() {
  command -v rustc >/dev/null && command -v x86_64-w64-mingw32-gcc >/dev/null &&
    [ -d "$(rustc --print sysroot)/lib/rustlib/$TARGET/lib" ]
}

build_with_toolchain() {
  local target_dir="$1"
  local cargo_home="${CARGO_HOME:-$HOME/.cargo}"
  CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER=x86_64-w64-mingw32-gcc \
    CARGO_TARGET_X86_64_PC_WINDOWS_GNU_RUSTFLAGS="$(target_rustflags "$cargo_home" "$REPO")" \
    cargo build --release --locked --target "$TARGET" --target-dir "$target_dir" "${CRATES[@]}"
}

# Runs a shell script in the chroot, in /build/marths (the repository, mounted read-only), with
# cargo set up for the Windows target: in_chroot_cargo COPY_TO SCRIPT [ARG...]; COPY_TO is
# mounted at /build/out. Debian's rustc has no std for the target: -Zbuild-std builds it from
# rust-src (RUSTC_BOOTSTRAP=1 allows the unstable flag on the stable compiler).
in_chroot_cargo() {
  local copy_to="$1" script="$2"
  shift 2
  mkdir -p "$copy_to"
  bash scripts/win64/chroot.sh run \
    --bind "$REPO" /build/marths ro --bind "$copy_to" /build/out rw -- \
    env RUSTC_BOOTSTRAP=1 \
    CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER=x86_64-w64-mingw32-gcc-posix \
    CARGO_TARGET_X86_64_PC_WINDOWS_GNU_RUSTFLAGS="$(target_rustflags /root/.cargo /build/marths)" \
    sh -c "set -e; cd /build/marths; $script" sh "$@"
}

# Builds in the chroot's target folder $1; the DLLs are copied to $2. Every checkout is mounted at
# the same /build/marths and cargo compares file times, so another checkout's newer build would
# pass for this one's: the project's own crates are always rebuilt (their fingerprints removed;
# std and the dependencies stay).
build_in_chroot() {
  in_chroot_cargo "$2" 'rm -rf "$1/'"$TARGET"'/release/.fingerprint/"marths-*
    cargo build -Zbuild-std=std,panic_unwind --release --locked \
    --target '"$TARGET"' --target-dir "$1" '"${CRATES[*]}"'
    for dll in '"${DLLS[*]}"'; do cp "$1/'"$TARGET"'/release/$dll" /build/out/; done' "$1"
}

route="${MARTHS_WIN64_ROUTE:-}"
if [ -z "$route" ]; then
  if toolchain_has_target; then route=toolchain; else route=chroot; fi
fi
case "$route" in
  toolchain)
    toolchain_has_target || {
      say "MARTHS_WIN64_ROUTE=toolchain, but rustc has no $TARGET standard library or x86_64-w64-mingw32-gcc is not on PATH"
      exit 1
    }
    ;;
  chroot)
    if ! reason="$(bash scripts/win64/chroot.sh check)"; then
      if $if_possible; then
        say "SKIPPED: no Rust toolchain with the $TARGET target here, and this machine cannot host the build chroot: $reason"
        exit 0
      fi
      say "this machine cannot host the build chroot: $reason"
      exit 1
    fi
    bash scripts/win64/chroot.sh ensure
    ;;
  *)
    say "MARTHS_WIN64_ROUTE=$route: expected toolchain or chroot"
    exit 2
    ;;
esac

started=$SECONDS
say "building ${DLLS[*]} ($route route)"
if [ "$route" = toolchain ]; then
  build_with_toolchain "$REPO/target"
else
  build_in_chroot /build/target "$OUT"
fi
say "built in $((SECONDS - started)) s:"
(cd "$OUT" && sha256sum "${DLLS[@]}") | tee "$OUT/marths-win64.sha256" >&2

if $reproducible; then
  second="$(mktemp -d)"
  trap 'rm -rf "$second"' EXIT
  say "second build from an empty target folder, for the determinism check"
  started=$SECONDS
  if [ "$route" = toolchain ]; then
    build_with_toolchain "$second"
    cp "${DLLS[@]/#/$second/$TARGET/release/}" "$second/"
  else
    bash scripts/win64/chroot.sh run -- rm -rf /build/target-second
    build_in_chroot /build/target-second "$second"
    bash scripts/win64/chroot.sh run -- rm -rf /build/target-second
  fi
  say "second build in $((SECONDS - started)) s:"
  (cd "$second" && sha256sum "${DLLS[@]}") >&2
  if (cd "$second" && sha256sum --quiet -c "$OUT/marths-win64.sha256" >&2); then
    say "determinism check passed: both builds gave the same bytes"
  else
    say "determinism check FAILED: the two builds differ"
    exit 1
  fi
fi

if $fmi2_tests; then
  say "the unit tests of crates/fmi2 (resource URIs among them), built for Windows, under wine:"
  # cargo prints the test executable's name (it has a hash); wine runs it. (Through a file, not
  # `tee /dev/stderr`: that would truncate a log file that stderr is redirected to.)
  find_exe='sed -n "s/.*Executable unittests src\/lib.rs (\(.*\.exe\)).*/\1/p"'
  if [ "$route" = chroot ]; then
    in_chroot_cargo "$OUT" 'cargo test -Zbuild-std=std,panic_unwind --release --locked \
        --target '"$TARGET"' --target-dir /build/target -p marths-fmi2 --lib --no-run 2>/tmp/build.log ||
        { cat /tmp/build.log >&2; exit 1; }
      cat /tmp/build.log >&2
      exe=$('"$find_exe"' /tmp/build.log)
      [ -n "$exe" ] || { echo "cargo reported no test executable" >&2; exit 1; }
      cd /tmp && wine "$exe"'
  elif command -v wine >/dev/null; then
    log="$(mktemp)"
    CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER=x86_64-w64-mingw32-gcc \
      cargo test --release --locked --target "$TARGET" -p marths-fmi2 --lib --no-run 2>"$log" ||
      { cat "$log" >&2; exit 1; }
    cat "$log" >&2
    exe=$(eval "$find_exe" '"$log"')
    rm -f "$log"
    [ -n "$exe" ] || { say "cargo reported no test executable"; exit 1; }
    wine "$exe"
  else
    say "SKIPPED the fmi2 unit tests under wine: no wine on PATH (the toolchain route has no chroot)"
  fi
fi
