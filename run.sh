#!/usr/bin/env bash
# The main job: set up on first use, then run the paper's scenario and write a run folder.
# Extra arguments go to `shaped-control run` (see `./run.sh --help`).
source "$(dirname "$0")/scripts/env.sh"
exec "$SC_VENV/bin/python" -m shaped_control run "$@"
