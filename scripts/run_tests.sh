#!/usr/bin/env bash
# The test command: set up the venv, lint (ruff), type-check the core (mypy), run the whole pytest suite.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/ros_env.sh
./scripts/setup_venv.sh
VENV=${VENV:-.venv}
# The optional Ray extra, so the Ray campaign test runs here and in CI (the demo does not need it).
"$VENV/bin/pip" install --quiet --disable-pip-version-check -r requirements-ray.txt
echo "ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
"$VENV/bin/ruff" check .
"$VENV/bin/mypy" centauro_payload_walk sim_bridge --exclude 'centauro_payload_walk/(ros|cli)/'
set +e
"$VENV/bin/pytest" "$@"
status=$?
set -e
if [ "$status" -eq 5 ]; then
  echo "pytest collected no tests: failing" >&2
  exit 1
fi
exit "$status"
