#!/usr/bin/env bash
# Installs the system libraries gplvm_ik builds against, when they are
# missing: Eigen, NLopt, OpenBLAS (BLAS + LAPACK), GoogleTest, CMake, Ninja.
# Debian/Ubuntu only (apt-get); elsewhere it says what to install and stops.
# Optional programs the tests use when present (--browser: Chromium for the
# report's viewer test, the posing page's tests, bench_pose.py and the
# docs' test; --blender: Blender for the BVH and glTF interop tests;
# --node: Node.js and npm for the glTF validator; --blender-python: what an
# installed Blender's Python needs for them) are installed the same way;
# when that fails the script says so and succeeds, and those tests skip.
set -euo pipefail

packages=(libeigen3-dev libnlopt-dev libopenblas-dev libgtest-dev cmake ninja-build g++ python3-venv)
if [ "${1:-}" = "--bench" ]; then packages+=(libbenchmark-dev); fi
# libFuzzer and clang's sanitizer runtimes for `make fuzz` / `make sanitize`.
if [ "${1:-}" = "--fuzz" ]; then packages+=(clang libclang-rt-14-dev libfuzzer-14-dev); fi
optional=""
if [ "${1:-}" = "--browser" ]; then packages=(chromium); optional="the report's browser test"; fi
if [ "${1:-}" = "--node" ]; then packages=(nodejs npm); optional="the glTF validator test"; fi
# Blender's glTF importer imports numpy (Debian's blender does not depend on it).
if [ "${1:-}" = "--blender" ]; then packages=(blender python3-numpy); optional="the Blender BVH and glTF tests"; fi
# What a Blender already installed (an animator's) needs for the tests that
# `make test` runs whenever Blender is there; nothing when it is not.
if [ "${1:-}" = "--blender-python" ]; then
  command -v blender >/dev/null 2>&1 || exit 0
  packages=(python3-numpy); optional="the Blender glTF tests"
fi

if ! command -v dpkg-query >/dev/null 2>&1; then
  cat >&2 <<'MSG'
gplvm_ik: not a Debian-like system; install these yourself, then rerun:
  Eigen 3.3+, NLopt 2.7+, a LAPACK (OpenBLAS recommended), GoogleTest, CMake 3.18+, Ninja
  conda-forge: conda install -c conda-forge eigen nlopt openblas gtest cmake ninja
  Homebrew:    brew install eigen nlopt openblas googletest cmake ninja
MSG
  exit 0
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "gplvm_ik: installing system packages: ${missing[*]}"
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
if [ -n "$optional" ]; then
  if ! { $sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends \
         "${missing[@]}" >/dev/null; }; then
    echo "gplvm_ik: could not install ${missing[*]}: $optional will be skipped" >&2
  fi
  exit 0
fi
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
