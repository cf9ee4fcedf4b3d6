#!/bin/sh
# Set up .venv with a Python >= 3.12 found on this machine, install the package with its
# test extra at the versions of constraints.txt (those the test suite last passed with), then
# run one job:
#   sh bootstrap.sh demo   the default impact analysis (writes demo-out/, ends with a posterior plot)
#   sh bootstrap.sh test   the test suite (what CI runs)
#   sh bootstrap.sh ARGS   any granular-dating command, e.g. "forward --delta 0.1 --times 1,10 --json"
#   sh bootstrap.sh --upgrade JOB   the same with the newest versions pyproject.toml allows;
#                          "--upgrade test" rewrites constraints.txt when the suite passes
# Set PYTHON=/path/to/python3.12 to choose the interpreter yourself.
set -eu
cd "$(dirname "$0")"

upgrade=0
if [ "${1:-}" = "--upgrade" ]; then
    upgrade=1
    shift
fi

is_new_enough() {
    "$1" -c 'import sys, venv; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1
}

find_python() {
    if [ -n "${PYTHON:-}" ]; then
        if is_new_enough "$PYTHON"; then echo "$PYTHON"; return 0; fi
        echo "bootstrap: PYTHON=$PYTHON is not a Python >= 3.12 with venv" >&2; return 1
    fi
    for c in python3 python3.14 python3.13 python3.12 python; do
        if command -v "$c" >/dev/null 2>&1 && is_new_enough "$c"; then command -v "$c"; return 0; fi
    done
    # interpreters installed beside the default one (pyenv, /usr/local, /opt): newest first
    roots=""
    if command -v pyenv >/dev/null 2>&1; then roots="$(pyenv root 2>/dev/null)/versions"; fi
    for c in $(ls -d $roots/3.* "$HOME"/.pyenv/versions/3.* 2>/dev/null | sort -t. -k2,2nr -k3,3nr); do
        if [ -x "$c/bin/python3" ] && is_new_enough "$c/bin/python3"; then echo "$c/bin/python3"; return 0; fi
    done
    for c in /usr/local/bin/python3.1[2-9] /usr/bin/python3.1[2-9] /opt/*/bin/python3.1[2-9]; do
        if [ -x "$c" ] && is_new_enough "$c"; then echo "$c"; return 0; fi
    done
    echo "bootstrap: no Python >= 3.12 found; install one or set PYTHON=/path/to/python3.12" >&2
    return 1
}

if [ ! -x .venv/bin/python ] || ! is_new_enough .venv/bin/python; then
    py=$(find_python)
    echo "bootstrap: creating .venv with $py ($("$py" -c 'import sys; print(sys.version.split()[0])'))" >&2
    rm -rf .venv
    "$py" -m venv .venv
fi
stamp=.venv/.granular_dating-installed
pip="python -m pip --quiet --disable-pip-version-check"
want=$(cat pyproject.toml constraints.txt | cksum)
if [ "$upgrade" = 1 ]; then
    echo "bootstrap: installing granular_dating with the newest versions of its dependencies" >&2
    .venv/bin/$pip install --upgrade pip
    .venv/bin/$pip install --upgrade --upgrade-strategy eager -e ".[test]"
    echo "upgraded" > "$stamp"  # the next run without --upgrade goes back to constraints.txt
elif [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    echo "bootstrap: installing granular_dating and its dependencies (constraints.txt) into .venv" >&2
    .venv/bin/$pip install --upgrade pip
    .venv/bin/$pip install -c constraints.txt -e ".[test]"
    echo "$want" > "$stamp"
fi

job="${1:-demo}"
[ $# -gt 0 ] && shift
if [ "$upgrade" = 1 ] && [ "$job" = test ]; then
    # the suite passed with the newest versions: they become the constraints
    .venv/bin/python -m pytest "$@"
    { echo "# The versions the test suite last passed with (pip freeze of .venv, without"
      echo "# granular_dating): bootstrap.sh installs these; 'sh bootstrap.sh --upgrade test'"
      echo "# rewrites this file after a passing run with the newest versions."
      .venv/bin/$pip freeze --exclude-editable | grep -v -i '^granular[-_]dating'
    } > constraints.txt
    echo "bootstrap: the suite passed; constraints.txt now holds these versions" >&2
    cat pyproject.toml constraints.txt | cksum > "$stamp"
    exit 0
fi
case "$job" in
    test) exec .venv/bin/python -m pytest "$@" ;;
    demo) exec .venv/bin/granular-dating demo "$@" ;;
    *)    exec .venv/bin/granular-dating "$job" "$@" ;;
esac
