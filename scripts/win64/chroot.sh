#!/usr/bin/env bash
# The Debian sid chroot that builds the win64 FMU binaries and runs them under wine, on a Linux
# machine whose Rust toolchain has no Windows target (see docs/platforms.md).
#
#   bash scripts/win64/chroot.sh check     can this machine host it? (exit 0, or 2 and the reason)
#   bash scripts/win64/chroot.sh ensure    create it once (about 4 min, 5 GB), or reuse it
#   bash scripts/win64/chroot.sh run [--bind HOST_DIR CHROOT_DIR ro|rw]... -- COMMAND...
#                                          run COMMAND inside (the chroot's /build/target and
#                                          wine prefix persist; /tmp is fresh every time)
#   bash scripts/win64/chroot.sh path      print where it is
#   bash scripts/win64/chroot.sh remove    delete it (the next `ensure` makes a new one)
#
# Where: $MARTHS_WIN64_CHROOT (default /var/cache/marths/win64-sid), outside any clone so that
# every clone and worktree on the machine reuses it. Packages: scripts/win64/packages.txt, pinned;
# a change there (or to LAYOUT below) makes `ensure` build a new chroot. Needs root, 10 GB free
# to create, and mount namespaces (unshare): every `run` mounts /proc, /dev and its --bind
# folders in a private namespace that vanishes with it, so nothing stays mounted on the host.
# Runs are serialised with a lock file beside the chroot.
set -euo pipefail

HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="${MARTHS_WIN64_CHROOT:-/var/cache/marths/win64-sid}"
# The Debian archive the host's apt uses (its first "deb" source whose URI ends in /debian, from
# /etc/apt/sources.list, *.list and deb822 *.sources), so the chroot is created wherever apt works;
# MARTHS_DEBIAN_MIRROR overrides it.
host_mirror() {
  local f
  for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list /etc/apt/sources.list.d/*.sources; do
    [ -r "$f" ] || continue
    case "$f" in
      *.sources)
        # deb822: a stanza's "URIs:" line (several URIs possible), Types including deb.
        awk 'BEGIN { IGNORECASE = 1 }
             /^[[:space:]]*$/ { if (deb && uri != "") { print uri; exit } deb = 0; uri = ""; next }
             /^Types:/ { deb = ($0 ~ /[[:space:]]deb([[:space:]]|$)/) }
             /^URIs:/ { for (i = 2; i <= NF; i++) if ($i ~ /\/debian\/?$/ && uri == "") uri = $i }
             END { if (deb && uri != "") print uri }' "$f" ;;
      *)
        # One-line format: deb [options] URI suite components.
        awk '$1 == "deb" { for (i = 2; i <= NF; i++) if ($i ~ /^[a-z+]+:\/\// ) { if ($i ~ /\/debian\/?$/) print $i; break } }' "$f" ;;
    esac
  done | head -n 1 | sed 's:/$::'
}
MIRROR="${MARTHS_DEBIAN_MIRROR:-$(host_mirror)}"
PINS="$HERE/packages.txt"
# Bump when the chroot's set-up (below) changes in a way an existing chroot lacks.
LAYOUT=1
MIN_FREE_GB=10
WINEPREFIX_IN_CHROOT=/opt/marths/wine
# The host's CA bundle: crates.io is reached through a re-signing proxy whose CA only the host has.
HOST_CA=/etc/ssl/certs/ca-certificates.crt
CHROOT_CA=/etc/marths-host-ca.crt

say() { echo "win64 chroot: $*" >&2; }
die() { say "error: $*"; exit 1; }

# Retries a command that may fail on a network hiccup: retry TRIES COMMAND...
retry() {
  local tries=$1 n=1
  shift
  until "$@"; do
    if [ "$n" -ge "$tries" ]; then
      say "failed $tries times: $*"
      return 1
    fi
    say "attempt $n of $tries failed, retrying in $((n * 10)) s: $*"
    sleep $((n * 10))
    n=$((n + 1))
  done
}

pins() { grep -v -e '^#' -e '^[[:space:]]*$' "$PINS"; }

stamp() {
  { echo "layout $LAYOUT"; echo "mirror $MIRROR"; pins; } | sha256sum | cut -d' ' -f1
}

# The reason this machine cannot host the chroot, or nothing. $1 = "create" also checks disk.
unfit_reason() {
  if [ "$(id -u)" -ne 0 ]; then
    echo "not root (debootstrap and chroot need root)"
    return
  fi
  if ! unshare --mount --pid --fork --propagation private true 2>/dev/null; then
    echo "no mount namespaces here (unshare --mount --pid failed), so the chroot's /proc and /dev cannot be mounted"
    return
  fi
  if [ "${1:-}" = create ]; then
    local dir="$ROOT"
    while [ ! -d "$dir" ]; do dir="$(dirname "$dir")"; done
    local free_kb
    free_kb=$(df -Pk "$dir" | awk 'NR == 2 { print $4 }')
    if [ "$free_kb" -lt $((MIN_FREE_GB * 1024 * 1024)) ]; then
      echo "under $MIN_FREE_GB GB free on the disk of $dir ($((free_kb / 1024 / 1024)) GB): the chroot and its build folders take about 6 GB"
      return
    fi
  fi
}

is_current() { [ -f "$ROOT/etc/marths-win64-stamp" ] && [ "$(cat "$ROOT/etc/marths-win64-stamp")" = "$(stamp)" ]; }

# Refuses to delete a folder with anything mounted below it (a run in progress elsewhere).
safe_remove() {
  local dir="$1"
  [ -e "$dir" ] || return 0
  if awk -v d="$dir/" 'index($5, d) == 1 { found = 1 } END { exit !found }' /proc/self/mountinfo; then
    die "$dir has file systems mounted below it; unmount them first"
  fi
  rm -rf --one-file-system "$dir"
}

# in_root DIR [--bind SRC DST MODE]... -- COMMAND...: COMMAND in the chroot DIR, in private mount
# and PID namespaces (their mounts and processes, wineserver included, end with COMMAND).
in_root() {
  local dir="$1"
  shift
  # (Explicit checks: this runs under `retry`, where set -e does not apply.)
  mkdir -p "$dir$(dirname "$CHROOT_CA")" && cp "$HOST_CA" "$dir$CHROOT_CA" &&
    cat /etc/resolv.conf >"$dir/etc/resolv.conf" || {
    say "cannot copy the host's CA bundle and resolv.conf into $dir"
    return 1
  }
  unshare --mount --pid --fork --propagation private /bin/bash -c '
    set -euo pipefail
    r=$1; shift
    mount -t proc proc "$r/proc" 2>/dev/null || mount --rbind /proc "$r/proc"
    mount --rbind /dev "$r/dev"
    mount -t tmpfs -o mode=1777 tmpfs "$r/tmp"
    while [ "$1" = --bind ]; do
      src=$2 dst=$3 mode=$4; shift 4
      mkdir -p "$r$dst"
      mount --bind "$src" "$r$dst"
      if [ "$mode" = ro ]; then mount -o remount,bind,ro "$r$dst"; fi
    done
    [ "$1" = -- ] || { echo "chroot.sh run: expected --bind SRC DST ro|rw or --, got $1" >&2; exit 2; }
    shift
    exec chroot "$r" /usr/bin/env -i \
      PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
      HOME=/root LANG=C.UTF-8 TERM=dumb XDG_RUNTIME_DIR=/tmp \
      SSL_CERT_FILE='"$CHROOT_CA"' CARGO_HTTP_CAINFO='"$CHROOT_CA"' \
      CARGO_NET_RETRY=5 CARGO_TERM_COLOR=never \
      WINEPREFIX='"$WINEPREFIX_IN_CHROOT"' WINEDEBUG=-all WINEDLLOVERRIDES="mscoree,mshtml=" \
      "$@"
  ' bash "$dir" "$@"
}

create() {
  local reason
  reason="$(unfit_reason create)"
  [ -z "$reason" ] || die "$reason"
  if ! command -v debootstrap >/dev/null; then
    say "installing debootstrap on the host"
    retry 3 apt-get update -qq
    DEBIAN_FRONTEND=noninteractive retry 3 apt-get install -y -qq debootstrap >/dev/null
  fi
  local new="$ROOT.partial"
  safe_remove "$new"
  mkdir -p "$(dirname "$ROOT")"
  if [ -z "$MIRROR" ]; then
    say "the host's apt sources name no Debian archive (a URI ending in /debian): set MARTHS_DEBIAN_MIRROR"
    exit 1
  fi
  say "creating $ROOT from $MIRROR (debootstrap sid, then $(pins | wc -l) pinned packages)"
  local started=$SECONDS
  # debootstrap cannot resume: a failed attempt starts again from an empty folder.
  retry 3 bash -c 'rm -rf --one-file-system "$1" && debootstrap --variant=minbase sid "$1" "$2" >"$1.log" 2>&1 || { tail -20 "$1.log" >&2; exit 1; }' \
    bash "$new" "$MIRROR"
  rm -f "$new.log"
  # This mirror's sid Release files are past their Valid-Until date (a frozen snapshot).
  cat >"$new/etc/apt/apt.conf.d/90marths" <<'EOF'
Acquire::Check-Valid-Until "false";
Acquire::Retries "5";
APT::Install-Recommends "false";
APT::Install-Suggests "false";
EOF
  echo "deb $MIRROR sid main" >"$new/etc/apt/sources.list"
  # In a chroot, services must not start.
  printf '#!/bin/sh\nexit 101\n' >"$new/usr/sbin/policy-rc.d"
  chmod 755 "$new/usr/sbin/policy-rc.d"
  retry 3 in_root "$new" -- apt-get update -qq
  local -a pinned
  mapfile -t pinned < <(pins)
  retry 3 in_root "$new" -- env DEBIAN_FRONTEND=noninteractive \
    apt-get install -y -qq -o Dpkg::Use-Pty=0 "${pinned[@]}" >/dev/null
  in_root "$new" -- apt-get clean
  say "creating the wine prefix"
  # wineboot returns before the wine server has written the registry: wait for the server.
  in_root "$new" -- sh -c 'mkdir -p "$(dirname "$WINEPREFIX")" &&
    wineboot --init >/tmp/wineboot.log 2>&1; /usr/lib/x86_64-linux-gnu/wine/wineserver -w;
    [ -f "$WINEPREFIX/system.reg" ] || { tail -20 /tmp/wineboot.log; exit 1; }' ||
    die "wineboot did not create the wine prefix"
  mkdir -p "$new/build/target"
  in_root "$new" -- dpkg-query -W -f '${Package}=${Version}\n' >"$new/etc/marths-win64-manifest.txt"
  # Only the pins are required; the rest is what the mirror had. Say where it differs from the
  # packages recorded in scripts/win64/manifest.txt.
  local drift
  drift="$(diff <(grep -v '^#' "$HERE/manifest.txt") "$new/etc/marths-win64-manifest.txt" | grep '^[<>]' || true)"
  if [ -n "$drift" ]; then
    say "the chroot's packages differ from scripts/win64/manifest.txt (< recorded, > now):"
    echo "$drift" >&2
  fi
  stamp >"$new/etc/marths-win64-stamp"
  safe_remove "$ROOT"
  mv "$new" "$ROOT"
  say "created in $((SECONDS - started)) s; $(du -sh --one-file-system "$ROOT" | cut -f1) on disk"
}

with_lock() {
  mkdir -p "$(dirname "$ROOT")"
  exec 9>"$ROOT.lock"
  flock -w 3600 9 || die "waited an hour for the lock $ROOT.lock"
  "$@"
}

ensure() {
  if is_current; then
    return 0
  fi
  [ -d "$ROOT" ] && say "$ROOT is from other pins or an older layout: building a new one"
  create
}

cmd="${1:-}"
shift || true
case "$cmd" in
  check)
    if [ -f "$ROOT/etc/marths-win64-stamp" ] && is_current; then
      reason="$(unfit_reason)"
    else
      reason="$(unfit_reason create)"
    fi
    if [ -n "$reason" ]; then
      echo "$reason"
      exit 2
    fi
    ;;
  ensure) with_lock ensure ;;
  run)
    is_current || die "no current chroot at $ROOT: run 'bash scripts/win64/chroot.sh ensure' first"
    with_lock in_root "$ROOT" "$@"
    ;;
  path) echo "$ROOT" ;;
  remove) with_lock bash -c "$(declare -f say die safe_remove); safe_remove '$ROOT.partial'; safe_remove '$ROOT'" ;;
  *)
    awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0" >&2
    exit 2
    ;;
esac
