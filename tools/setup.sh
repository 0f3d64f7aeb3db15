#!/usr/bin/env bash
# Installs everything cow needs from Debian's packages (idempotent) and extracts the
# Sweet Home 3D application resources (textures, default catalog) without Java.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libembree-dev libopencv-dev libtbb-dev libsuitesparse-dev
  librecast-dev libtinyobjloader-dev nlohmann-json3-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev libzip-dev zlib1g-dev
  libdnnl-dev libpcre2-dev libavcodec-dev libavformat-dev libavutil-dev
  sweethome3d-furniture
)

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The sweethome3d application package is only unpacked (its jar holds the default catalog
# and textures); installing it would pull in a Java runtime we do not need.
CACHE="${COW_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/cow}"
SH3D_DIR="$CACHE/sweethome3d"
JAR="$SH3D_DIR/usr/share/sweethome3d/sweethome3d.jar"
if [ ! -f "$JAR" ]; then
  echo "setup: extracting the sweethome3d package into $SH3D_DIR"
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  (cd "$tmp" && apt-get download sweethome3d >/dev/null 2>&1) || {
    $SUDO apt-get update -qq
    (cd "$tmp" && apt-get download sweethome3d)
  }
  mkdir -p "$SH3D_DIR"
  dpkg-deb -x "$tmp"/sweethome3d_*.deb "$SH3D_DIR"
  dpkg-deb -f "$tmp"/sweethome3d_*.deb Version >"$SH3D_DIR/VERSION"
fi
[ -f "$JAR" ] || { echo "setup: $JAR missing after extraction" >&2; exit 2; }
echo "setup: ok (cache $CACHE)"
