# shellcheck shell=bash
# Sourced by run.sh and test.sh: make the project-local venv (first use, or when
# requirements.lock or setup.py changed) and set the ROS 2 environment for this repository.
set -euo pipefail

SC_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SC_VENV="${SC_VENV:-$SC_ROOT/.venv}"
SC_LOCK="$SC_ROOT/requirements.lock"

sc_find_python() {
    local candidate
    for candidate in "${SC_PYTHON:-}" python3.11 python3.12 python3.13 python3.10 python3; do
        [ -n "$candidate" ] || continue
        if command -v "$candidate" >/dev/null 2>&1 \
            && "$candidate" -c 'import sys; sys.exit(not (3, 10) <= sys.version_info[:2] <= (3, 13))' 2>/dev/null; then
            command -v "$candidate"
            return 0
        fi
    done
    echo "error: no Python 3.10-3.13 found (the ROS 2 Jazzy wheels need one); set SC_PYTHON" >&2
    return 1
}

sc_bootstrap() {
    local stamp="$SC_VENV/.lock.sha256" want
    # the lock and setup.py (its entry points make the executables) decide when to rebuild
    want="$(cat "$SC_LOCK" "$SC_ROOT/setup.py" | sha256sum | cut -d' ' -f1)"
    if [ -x "$SC_VENV/bin/python" ] && [ "$(cat "$stamp" 2>/dev/null)" = "$want" ]; then
        return 0
    fi
    local python
    python="$(sc_find_python)"
    echo "shaped_control: setting up $SC_VENV with $python (first use: a few minutes)" >&2
    "$python" -m venv "$SC_VENV"
    "$SC_VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$SC_LOCK"
    "$SC_VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
        --no-deps --no-build-isolation -e "$SC_ROOT"
    echo "$want" > "$stamp"
}

sc_bootstrap

# The venv root is an ament prefix: ament_index lookups (message definitions, packages) need it.
export AMENT_PREFIX_PATH="$SC_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# No network here, and parallel runs must not see each other.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
export MPLBACKEND=Agg
# The package's matrices are 4x4 to 6x6: BLAS threads only contend for the cores (on a
# loaded machine they made the set-up of a 1,000-plant sweep 60 times slower).
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
export PATH="$SC_VENV/bin:$PATH"
