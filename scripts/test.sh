#!/usr/bin/env bash
# Builds (installing what is missing), runs the libFuzzer targets for a bounded time each
# (scripts/fuzz.sh, $OCCFLOW_FUZZ_SECONDS, default 10) and the whole test suite on lavapipe,
# $(nproc) tests at a time. Extra arguments go to ctest (e.g. -R reliability).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/fuzz.sh "${OCCFLOW_FUZZ_SECONDS:-10}"
export VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json
cd build
ctest --output-on-failure -j"$(nproc)" "$@"
