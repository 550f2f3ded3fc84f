# shellcheck shell=bash
# Sourced by the scripts in scripts/ (not run on its own).
#
# - changes to the repository root;
# - creates the Python environment .venv on first use (python3 -m venv), installs
#   scripts/requirements.txt into it and then the harness itself, the package gearsim of
#   scripts/pyproject.toml, in editable mode without fetching anything (--no-deps
#   --no-build-isolation: its dependencies and setuptools are the pinned requirements); again
#   whenever either file (or the base interpreter) changes: a SHA-256 stamp of them is kept in
#   .venv/.requirements.stamp. Asking the base interpreter its version takes a tenth of a
#   second through a pyenv shim, so that is done only when a cheap fingerprint changed (the
#   two files, the interpreter's name, where PATH finds it and what selects a pyenv version,
#   the venv's interpreter binary; .venv/.requirements.quick);
# - byte-compiles the harness's sources when one is newer than the last compile;
# - puts .venv/bin first on PATH and exports VIRTUAL_ENV and MPLBACKEND=Agg.
#
# Quiet when nothing is to be done; pip's output goes to .venv/pip-install.log and is shown
# only when the install fails. The base interpreter is `python3`, or $COMBINING_GEAR_PYTHON.
# Two scripts started at once wait for each other (flock on .venv/.lock), so the environment
# is built once.

_cg_die() {
    echo "scripts/_env.sh: $*" >&2
    exit 1
}

_cg_sha256() {  # standard input -> its SHA-256 as hex
    if command -v sha256sum >/dev/null 2>&1; then
        sha256sum | cut -d' ' -f1
    else
        "$_cg_python" -c 'import hashlib, sys; print(hashlib.sha256(sys.stdin.buffer.read()).hexdigest())'
    fi
}

_cg_fingerprint() {  # REQ PROJ -> on standard output, what the full check depends on
    # The two files; which interpreter the command names and what selects it (a pyenv shim
    # picks its version from PYENV_VERSION, .python-version or pyenv's global version file);
    # and the venv's own interpreter binary (path, size, modification time: an upgrade in
    # place changes them).
    cat "$1" "$2"
    printf '%s\n' "$_cg_python" "$(command -v "$_cg_python" 2>/dev/null)" \
        "${PYENV_VERSION-}"
    cat .python-version "${PYENV_ROOT:-$HOME/.pyenv}/version" 2>/dev/null
    local real
    real="$(readlink -f .venv/bin/python 2>/dev/null)" && [ -n "$real" ] \
        && ls -lL --time-style=+%s.%N "$real" 2>/dev/null
    return 0
}

_cg_setup_venv() {
    local venv=.venv req=scripts/requirements.txt proj=scripts/pyproject.toml
    local stamp=.venv/.requirements.stamp
    local want have=""
    [ -f "$req" ] || _cg_die "missing $req"
    [ -f "$proj" ] || _cg_die "missing $proj"
    command -v "$_cg_python" >/dev/null 2>&1 \
        || _cg_die "'$_cg_python' not found: install CPython 3.11 (python3 with the venv module)"

    # The quick check, without starting an interpreter (through a pyenv shim that alone takes
    # a tenth of a second): what decides the full check below did not change since it last
    # passed. The file keeps the last few fingerprints that passed (a script started from
    # another finds python3 in .venv/bin, a command from the shell finds it elsewhere).
    local quick quick_stamp=.venv/.requirements.quick
    quick="$(_cg_fingerprint "$req" "$proj" | _cg_sha256)"
    if [ -f "$stamp" ] && [ -x "$venv/bin/python" ] && [ -f "$quick_stamp" ] \
            && grep -qxF "$quick" "$quick_stamp"; then
        return 0
    fi

    # The stamp covers the requirements, the package's metadata and the base interpreter's
    # version and location.
    want="$({ cat "$req" "$proj"; "$_cg_python" -c 'import sys; print(sys.version); print(sys.base_prefix)'; } \
            | _cg_sha256)"
    [ -f "$stamp" ] && have="$(cat "$stamp")"
    if [ "$want" = "$have" ] && [ -x "$venv/bin/python" ]; then
        _cg_remember "$quick" "$quick_stamp"
        return 0
    fi
    rm -f "$quick_stamp"

    if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import sys' >/dev/null 2>&1; then
        # Missing or broken: start afresh, keeping only the lock file we hold.
        find "$venv" -mindepth 1 -maxdepth 1 ! -name .lock -exec rm -rf {} +
        echo "scripts/_env.sh: creating the Python environment .venv (first use; takes a minute)" >&2
        "$_cg_python" -m venv "$venv" \
            || _cg_die "'$_cg_python -m venv' failed (on Debian: apt-get install python3-venv)"
    else
        echo "scripts/_env.sh: $req or $proj changed; updating .venv" >&2
    fi
    rm -f "$stamp"
    if ! "$venv/bin/python" -m pip install --disable-pip-version-check --no-input \
            -r "$req" >"$venv/pip-install.log" 2>&1; then
        tail -n 40 "$venv/pip-install.log" >&2
        _cg_die "pip install -r $req failed (full log: $venv/pip-install.log)"
    fi
    if ! "$venv/bin/python" -m pip install --disable-pip-version-check --no-input --no-deps \
            --no-build-isolation -e scripts >>"$venv/pip-install.log" 2>&1; then
        tail -n 40 "$venv/pip-install.log" >&2
        _cg_die "pip install -e scripts failed (full log: $venv/pip-install.log)"
    fi
    echo "$want" >"$stamp"
    _cg_remember "$quick" "$quick_stamp"
}

_cg_compile_harness() {
    # The byte code of the harness (scripts/gearsim, installed in editable mode), compiled
    # again when a source is newer than the last compile: pip compiles the packages it installs,
    # not an editable one, and with PYTHONDONTWRITEBYTECODE set Python never writes it, so
    # every command would compile the harness's modules anew (about a tenth of a second).
    local mark=.venv/.gearsim-compiled
    if [ ! -f "$mark" ] || [ -n "$(find scripts/gearsim -name '*.py' -newer "$mark" -print -quit)" ]
    then
        touch "$mark.new"
        .venv/bin/python -m compileall -q scripts/gearsim >/dev/null 2>&1 && mv -f "$mark.new" "$mark"
    fi
    return 0
}

_cg_remember() {  # FINGERPRINT FILE: add it to the last few kept in FILE
    { [ -f "$2" ] && tail -n 7 "$2"; echo "$1"; } >"$2.new" && mv -f "$2.new" "$2"
}

_cg_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$_cg_root" || _cg_die "cannot cd to $_cg_root"
_cg_python="${COMBINING_GEAR_PYTHON:-python3}"

mkdir -p .venv || _cg_die "cannot create .venv"
if command -v flock >/dev/null 2>&1; then
    exec 9>.venv/.lock
    flock 9
    _cg_setup_venv
    _cg_compile_harness
    flock -u 9
    exec 9>&-
else
    _cg_setup_venv
    _cg_compile_harness
fi

export VIRTUAL_ENV="$_cg_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
export MPLBACKEND=Agg
export PIP_DISABLE_PIP_VERSION_CHECK=1
unset PYTHONHOME
unset _cg_root _cg_python
