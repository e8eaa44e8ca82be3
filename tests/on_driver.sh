#!/usr/bin/env bash
# Runs a test executable on the Vulkan driver whose ICD manifest is $1 (the ctest entries
# swiftshader_*): exits 77 (ctest: skipped), saying why, when that driver is not installed.
set -u
icd="$1"
shift
if [ ! -f "$icd" ]; then
  echo "skipped: no Vulkan driver at $icd (scripts/swiftshader.sh fetches SwiftShader)"
  exit 77
fi
export VK_ICD_FILENAMES="$icd"
exec "$@"
