#!/usr/bin/env bash
# The main job: builds (installing what is missing) and runs the demo.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
exec build/occflow demo "$@"
