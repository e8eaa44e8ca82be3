#!/usr/bin/env bash
# Fetches SwiftShader's Vulkan driver (a second, independent CPU implementation of Vulkan)
# from Debian 12's chromium-common package, without installing Chromium: the .deb is
# downloaded and unpacked into a cache folder. Prints the driver's ICD manifest, for
# VK_ICD_FILENAMES. Idempotent; used by scripts/setup.sh (the test suite's SwiftShader
# entries need it).
# Usage: scripts/swiftshader.sh   ($OCCFLOW_SWIFTSHADER_DIR, default ~/.cache/occflow/swiftshader)
set -euo pipefail
dir="${OCCFLOW_SWIFTSHADER_DIR:-${HOME:-/root}/.cache/occflow/swiftshader}"
icd="$dir/usr/lib/chromium/vk_swiftshader_icd.json"
if [ -f "$icd" ] && [ -f "$dir/usr/lib/chromium/libvk_swiftshader.so" ]; then
  echo "$icd"
  exit 0
fi
mkdir -p "$dir"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
if ! (cd "$tmp" && apt-get download chromium-common >/dev/null 2>&1); then
  # The package lists may be missing on a fresh machine.
  if [ "$(id -u)" -eq 0 ]; then apt-get update -qq >/dev/null 2>&1 || true; fi
  (cd "$tmp" && apt-get download chromium-common >/dev/null 2>&1) || {
    echo "swiftshader: could not download chromium-common (apt-get download); the SwiftShader tests will be skipped" >&2
    exit 1
  }
fi
# Only the driver: the rest of the package (Chromium's resources) is not unpacked.
dpkg-deb --fsys-tarfile "$tmp"/chromium-common_*.deb |
  tar -x -C "$dir" ./usr/lib/chromium/libvk_swiftshader.so ./usr/lib/chromium/vk_swiftshader_icd.json
echo "$icd"
