#!/usr/bin/env bash
# The main job: set up the venv, run the payload demo (records a bag under bags/ and prints its analysis).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/ros_env.sh
./scripts/setup_venv.sh
VENV=${VENV:-.venv}
exec "$VENV/bin/payload_walk" demo "$@"
