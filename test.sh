#!/usr/bin/env bash
# The whole test suite (lint included): set up on first use, then pytest.
# Extra arguments go to pytest, e.g. `./test.sh -k shaper -x`.
source "$(dirname "$0")/scripts/env.sh"
cd "$SC_ROOT"
"$SC_VENV/bin/ruff" check .
exec "$SC_VENV/bin/python" -m pytest "$@"
