# Sourced by the bench scripts (from the repository root): `bench_venv MODULES PACKAGE…` makes
# the benchmarks' Python environment bench/.venv once, installing the PyPI packages, and sets
# VENV and PY (its python). MODULES (comma-separated) must import for an existing one to do.
bench_venv() {
  local modules=$1
  shift
  VENV=bench/.venv
  if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import $modules" 2>/dev/null; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q "$@"
  fi
  PY="$VENV/bin/python"
}
