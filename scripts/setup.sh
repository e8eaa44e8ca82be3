#!/usr/bin/env bash
# Installs any missing Debian 12 package the project needs (as root), fetches SwiftShader
# (scripts/swiftshader.sh) and builds the project.
# Usage: scripts/setup.sh   (idempotent; used by scripts/demo.sh and scripts/test.sh)
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  mesa-vulkan-drivers libvulkan-dev vulkan-tools vulkan-validationlayers
  glslang-tools spirv-tools
  libopencv-dev libopencv-contrib-dev libglm-dev libgtest-dev
  nlohmann-json3-dev libcli11-dev libfmt-dev
  openmpi-bin libopenmpi-dev
  clang libclang-rt-14-dev
)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: missing packages and not root; run as root or install them: ${missing[*]}" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# SwiftShader, a second Vulkan driver for the test suite (not fatal: its tests then skip).
scripts/swiftshader.sh >/dev/null || true

if [ ! -f build/build.ninja ]; then
  cmake --preset release -DOCCFLOW_WERROR=ON >/dev/null
fi
cmake --build build -j"$(nproc)"
