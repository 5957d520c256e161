# Sourced: makes target/pyenv (a venv with Pinocchio, numpy and iceoryx2) if it is missing and
# exports BIPED_PYTHON, the interpreter the tests and benchmarks use for the Pinocchio reference
# and for the Python controller example (examples/python/, iceoryx2's Python package).
_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_venv="$_root/target/pyenv"
# Re-installed when scripts/requirements.txt changes (the stamp is its copy at the last install).
# cmeel-eigen and cmeel-urdfdom-headers are header-only: the C++ Pinocchio benchmark
# (plant/benches/dynamics.rs) compiles against the wheel, which ships neither.
_stamp="$_venv/requirements.installed.txt"
if ! "$_venv/bin/python" -c "import pinocchio, numpy, iceoryx2" >/dev/null 2>&1 \
  || ! cmp -s "$_root/scripts/requirements.txt" "$_stamp"; then
  echo "setting up $_venv (pip install -r scripts/requirements.txt) ..." >&2
  if ! python3 -m venv "$_venv" 2>/dev/null; then
    apt-get update -qq && apt-get install -y -qq python3-venv >/dev/null
    python3 -m venv "$_venv"
  fi
  "$_venv/bin/pip" install -q --upgrade pip >/dev/null
  "$_venv/bin/pip" install -q -r "$_root/scripts/requirements.txt"
  cp "$_root/scripts/requirements.txt" "$_stamp"
fi
export BIPED_PYTHON="$_venv/bin/python"
