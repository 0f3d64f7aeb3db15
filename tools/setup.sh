#!/usr/bin/env bash
# Installs everything cow's build, quick start and whole test suite need from Debian 12's
# packages (idempotent), and extracts the Sweet Home 3D application resources (textures, default
# catalog) without Java. Every package is named here: none is assumed to be present already or to
# come along as another's "recommends" (apt runs with --no-install-recommends).
set -euo pipefail

PACKAGES=(
  # Toolchain and build (CMake + Ninja, pkg-config for libzip and PCRE2; git to clone).
  build-essential cmake ninja-build pkg-config git
  # Engine and systems: ray casting (Embree), tasks (TBB), images (OpenCV), linear algebra
  # (Eigen, SuiteSparse), navmesh (Recast/Detour), models (tinyobjloader, libzip, zlib), JSON and
  # the command line (nlohmann-json, CLI11).
  libeigen3-dev libembree-dev libopencv-dev libtbb-dev libsuitesparse-dev
  librecast-dev libtinyobjloader-dev nlohmann-json3-dev libcli11-dev libzip-dev zlib1g-dev
  # CLIP (nn): oneDNN, whose CMake config requires OpenCL's headers and loader even on
  # the CPU (libdnnl-dev only recommends them); PCRE2 for the tokenizer.
  libdnnl-dev ocl-icd-opencl-dev opencl-headers libpcre2-dev
  # Episode videos (video): libavcodec (with x264), libavformat.
  libavcodec-dev libavformat-dev libavutil-dev
  # Houses: the free furniture catalogs of Sweet Home 3D; pugixml reads its homes (Home.xml);
  # TinyGLTF writes and reads glTF 2.0 binary scenes (.glb).
  sweethome3d-furniture libpugixml-dev libtinygltf-dev
  # The Python module (python/): pybind11 against Debian's own python3 and its headers, numpy
  # for the observation arrays, pytest for its tests, torch for training explorers (cow.learn),
  # with OpenBLAS as the system BLAS (OpenMP build, as torch's own threads): Debian's torch does
  # its matrix products through libblas.so.3, whose reference implementation is 30x slower.
  python3 python3-dev pybind11-dev python3-numpy python3-pytest python3-torch libopenblas0-openmp
  # Scale-out (cow eval under mpirun or srun): OpenMPI's library, headers and launcher.
  libopenmpi-dev openmpi-bin
  # Tests and benchmarks: GoogleTest, GoogleMock, Google Benchmark.
  libgtest-dev libgmock-dev libbenchmark-dev
  # Fuzzing the input readers: clang with libFuzzer and the sanitizer runtimes (compiler-rt),
  # clang's OpenMP runtime (the CLIP library uses OpenMP), llvm-symbolizer for readable reports.
  clang-14 libclang-rt-14-dev libomp-14-dev llvm-14
  # Browser tests of the report and the videos: headless Chromium, with a font to draw text.
  chromium fonts-dejavu-core
  # tools/get-clip-weights downloads over HTTPS.
  curl ca-certificates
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
