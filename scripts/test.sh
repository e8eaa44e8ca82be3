#!/usr/bin/env bash
# Builds (installing what is missing) and runs the whole test suite on lavapipe.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json
cd build
ctest --output-on-failure -j1 "$@"
