# Sourced: makes target/pyenv (a venv with Pinocchio and numpy) if it is missing and exports
# BIPED_PYTHON, the interpreter the tests and benchmarks use for the Pinocchio reference.
_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_venv="$_root/target/pyenv"
if ! "$_venv/bin/python" -c "import pinocchio, numpy" >/dev/null 2>&1; then
  echo "setting up $_venv (pip install pin numpy) ..." >&2
  if ! python3 -m venv "$_venv" 2>/dev/null; then
    apt-get update -qq && apt-get install -y -qq python3-venv >/dev/null
    python3 -m venv "$_venv"
  fi
  "$_venv/bin/pip" install -q --upgrade pip >/dev/null
  "$_venv/bin/pip" install -q -r "$_root/scripts/requirements.txt"
fi
export BIPED_PYTHON="$_venv/bin/python"
