#!/usr/bin/env bash
# Proves that the README's two commands work on a fresh Debian 12: builds a minimal Debian 12 root
# (debootstrap --variant=minbase, cached as a tarball), then in a chroot of a copy of it clones the
# commit under test and runs the README's ```sh commands exactly as written (the quick start, then
# the test suite). Fails with the first error it saw. Needs root (chroot, mounts).
#
# Usage: tools/fresh-check.sh [--keep] [--refresh] [--mirror URL]
#   --keep      leave the scratch root in place after the check (for a look inside)
#   --refresh   rebuild the cached minimal root
#   --mirror    the Debian archive to use (default: the machine's own Debian 12 apt sources)
#
# Only the scratch folder ($TMPDIR, else /var/tmp: cow-fresh-check.*) and the cache folder
# (<cache>/fresh-check: the root's tarball and the downloaded .deb files, so that later runs
# download nothing twice) are written; every mount is undone on every way out.
set -euo pipefail

REPO="$(cd "$(dirname "$0")/.." && pwd)"
CACHE="${COW_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/cow}"
STORE="$CACHE/fresh-check"
SUITE=bookworm
KEEP=0
REFRESH=0
MIRROR=""

say() { echo "fresh-check: $*"; }
fail() {
  echo "fresh-check: FAILED: $*" >&2
  exit 1
}

while [ $# -gt 0 ]; do
  case "$1" in
    --keep) KEEP=1 ;;
    --refresh) REFRESH=1 ;;
    --mirror)
      [ $# -ge 2 ] || fail "--mirror needs a URL"
      MIRROR="$2"
      shift
      ;;
    -h | --help)
      sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'
      exit 0
      ;;
    *) fail "unknown argument '$1' (see --help)" ;;
  esac
  shift
done

[ "$(id -u)" -eq 0 ] || fail "needs root to build and enter a chroot, and this is uid $(id -u): run it as root"
command -v git >/dev/null || fail "needs git on this machine to clone the commit under test"
ARCH="$(dpkg --print-architecture 2>/dev/null)" || fail "needs a Debian machine (dpkg) to build the root"
TARBALL="$STORE/debian-$SUITE-minbase-$ARCH.tar.gz"
ARCHIVES="$STORE/apt-archives"
COMMIT="$(git -C "$REPO" rev-parse HEAD)"
if [ -n "$(git -C "$REPO" status --porcelain --untracked-files=no)" ]; then
  say "note: $REPO has uncommitted changes; the check runs the commit $COMMIT without them"
fi

# The machine's own enabled Debian 12 sources as one-line entries "deb URI SUITE main": from
# sources.list files (one-line format) and .sources files (deb822).
host_debian_sources() {
  local files=()
  [ -f /etc/apt/sources.list ] && files+=(/etc/apt/sources.list)
  for f in /etc/apt/sources.list.d/*.list; do [ -f "$f" ] && files+=("$f"); done
  if [ ${#files[@]} -gt 0 ]; then
    sed -e 's/#.*//' -e 's/\[[^]]*\]//' "${files[@]}" | awk '$1 == "deb" { for (i = 4; i <= NF; i++) if ($i == "main") print $2, $3 }'
  fi
  for f in /etc/apt/sources.list.d/*.sources; do
    [ -f "$f" ] || continue
    awk '
      function flush(  n, m, i, j, U, S) {
        if (types ~ /(^| )deb( |$)/ && enabled != "no" && comps ~ /(^| )main( |$)/) {
          n = split(uris, U, " "); m = split(suites, S, " ")
          for (i = 1; i <= n; i++) for (j = 1; j <= m; j++) print U[i], S[j]
        }
        types = uris = suites = comps = enabled = ""
      }
      /^[ \t]*#/ { next }
      /^[ \t]*$/ { flush(); next }
      /^[A-Za-z-]+:/ {
        key = tolower(substr($0, 1, index($0, ":") - 1)); val = substr($0, index($0, ":") + 1)
        gsub(/^[ \t]+|[ \t]+$/, "", val)
        if (key == "types") types = val; else if (key == "uris") uris = val
        else if (key == "suites") suites = val; else if (key == "components") comps = val
        else if (key == "enabled") enabled = tolower(val)
      }
      END { flush() }' "$f"
  done
}

if [ -n "$MIRROR" ]; then
  SOURCES="$(printf '%s %s\n%s %s-updates\n' "$MIRROR" "$SUITE" "$MIRROR" "$SUITE")"
else
  SOURCES="$(host_debian_sources | awk -v s="$SUITE" '$1 !~ /^cdrom:/ && ($2 == s || $2 == s "-updates" || $2 == s "-security")' | sort -u)"
fi
MAIN_MIRROR="$(echo "$SOURCES" | awk -v s="$SUITE" '$2 == s { print $1; exit }')"
[ -n "$MAIN_MIRROR" ] || fail "no enabled Debian 12 ($SUITE) source with 'main' in /etc/apt: pass --mirror URL"

SCRATCH="$(mktemp -d "${TMPDIR:-/var/tmp}/cow-fresh-check.XXXXXX")"
ROOT="$SCRATCH/root"
LOGS="$SCRATCH/logs"
mkdir -p "$LOGS" "$STORE" "$ARCHIVES/partial"

mounted_under_scratch() { awk -v s="$SCRATCH/" 'index($2, s) == 1 { print $2 }' /proc/self/mounts; }

cleanup() {
  local rc=$?
  set +e
  # A process left running inside the root (a service a package started) would hold its mounts.
  for p in /proc/[0-9]*; do
    case "$(readlink "$p/root" 2>/dev/null)" in "$SCRATCH"/*) kill -9 "${p#/proc/}" 2>/dev/null ;; esac
  done
  mounted_under_scratch | sort -r | while read -r m; do umount "$m" 2>/dev/null || umount -l "$m"; done
  if [ -n "$(mounted_under_scratch)" ]; then
    echo "fresh-check: could not unmount everything under $SCRATCH; left it in place" >&2
  elif [ "$KEEP" -eq 1 ]; then
    say "kept $SCRATCH"
  elif [ "$rc" -ne 0 ]; then
    rm -rf "$ROOT"
    echo "fresh-check: logs kept in $LOGS" >&2
  else
    rm -rf "$SCRATCH"
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM HUP

phase_start=$SECONDS
phase_name=""
begin_phase() {
  phase_name="$1"
  phase_start=$SECONDS
  say "$phase_name..."
}
end_phase() { say "$phase_name took $((SECONDS - phase_start)) s"; }

# On a failed command: its exit code, the first line that looks like an error, and the log's end.
report_failure() {
  local log="$1" rc="$2" first
  first="$(grep -m1 -nE '(\*\*\*Failed|\[  FAILED  \]|^E: |CMake Error|Could NOT|: error:|fatal error|^cow: |No such file|command not found)' "$log" || true)"
  echo "----- last lines of $log -----" >&2
  tail -n 40 "$log" >&2
  echo "-----" >&2
  fail "$phase_name exited with $rc; first error: ${first:-none recognised (see the lines above)}"
}

# 1. The minimal Debian 12 root, built once and cached as a tarball.
if [ "$REFRESH" -eq 1 ] || [ ! -f "$TARBALL" ]; then
  begin_phase "building a minimal Debian 12 root (debootstrap --variant=minbase from $MAIN_MIRROR)"
  DEBOOTSTRAP="$(command -v debootstrap || true)"
  if [ -z "$DEBOOTSTRAP" ]; then
    # Unpacked, not installed: nothing outside the cache changes on this machine.
    command -v wget >/dev/null || fail "debootstrap needs wget on this machine"
    (cd "$SCRATCH" && apt-get download debootstrap >"$LOGS/debootstrap-download.log" 2>&1) ||
      report_failure "$LOGS/debootstrap-download.log" $?
    dpkg-deb -x "$SCRATCH"/debootstrap_*.deb "$SCRATCH/debootstrap"
    export DEBOOTSTRAP_DIR="$SCRATCH/debootstrap/usr/share/debootstrap"
    DEBOOTSTRAP="$SCRATCH/debootstrap/usr/sbin/debootstrap"
  fi
  "$DEBOOTSTRAP" --variant=minbase "$SUITE" "$SCRATCH/base" "$MAIN_MIRROR" >"$LOGS/debootstrap.log" 2>&1 ||
    report_failure "$LOGS/debootstrap.log" $?
  # The package lists and .deb files debootstrap fetched are not part of a fresh system.
  rm -rf "$SCRATCH/base/var/cache/apt/archives/"*.deb "$SCRATCH/base/var/lib/apt/lists/"*
  tar -C "$SCRATCH/base" -czf "$TARBALL.partial" .
  mv "$TARBALL.partial" "$TARBALL"
  rm -rf "$SCRATCH/base"
  end_phase
fi

# 2. A copy of it, with what any Debian machine has: its apt sources, DNS, /proc, /dev/pts, /dev/shm.
begin_phase "unpacking the root into $ROOT"
mkdir -p "$ROOT"
tar -C "$ROOT" -xzf "$TARBALL"
echo "$SOURCES" | awk '{ print "deb", $1, $2, "main" }' >"$ROOT/etc/apt/sources.list"
cp /etc/resolv.conf "$ROOT/etc/resolv.conf" 2>/dev/null || true
# As in any chroot: packages must not start services, which would outlive the check.
printf '#!/bin/sh\nexit 101\n' >"$ROOT/usr/sbin/policy-rc.d"
chmod +x "$ROOT/usr/sbin/policy-rc.d"
chroot "$ROOT" /bin/true 2>"$LOGS/chroot.log" || fail "this machine cannot chroot: $(head -1 "$LOGS/chroot.log")"
mount -t proc proc "$ROOT/proc"
mount -t sysfs sysfs "$ROOT/sys"
mkdir -p "$ROOT/dev/pts" "$ROOT/dev/shm"
mount -t devpts -o newinstance,ptmxmode=0666 devpts "$ROOT/dev/pts"
mount -t tmpfs -o mode=1777 tmpfs "$ROOT/dev/shm"
# Downloaded packages are kept between runs; apt checks each against the archive's index.
mount --bind "$ARCHIVES" "$ROOT/var/cache/apt/archives"
end_phase

begin_phase "cloning $COMMIT"
git clone --quiet --no-hardlinks "$REPO" "$ROOT/root/cow" >"$LOGS/clone.log" 2>&1 || report_failure "$LOGS/clone.log" $?
git -C "$ROOT/root/cow" checkout --quiet --detach "$COMMIT"
end_phase

# 3. The README's commands, as written, in a clean environment.
mapfile -t COMMANDS < <(awk '/^```sh[ \t]*$/ { inside = 1; next } /^```/ { inside = 0 } inside && NF' "$ROOT/root/cow/README.md")
[ ${#COMMANDS[@]} -eq 2 ] || fail "expected the README's two \`\`\`sh commands (quick start, tests), found ${#COMMANDS[@]}"
names=("quick start" "test suite")
for i in 0 1; do
  begin_phase "${names[$i]}: $ ${COMMANDS[$i]}"
  log="$LOGS/$(echo "${names[$i]}" | tr ' ' '-').log"
  rc=0
  chroot "$ROOT" /usr/bin/env -i HOME=/root USER=root LOGNAME=root LANG=C.UTF-8 TERM=dumb \
    PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    /bin/bash -c "cd /root/cow && ${COMMANDS[$i]}" </dev/null >"$log" 2>&1 || rc=$?
  [ "$rc" -eq 0 ] || report_failure "$log" "$rc"
  tail -n 3 "$log" | sed 's/^/  | /'
  end_phase
done
say "passed: the README's commands work on a fresh Debian 12 at $COMMIT"
