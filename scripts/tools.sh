# Sourced: installs the command-line tools the tests drive into target/tools if they are
# missing: iceoryx2's own CLI (`iox2`, crate iceoryx2-cli, the iceoryx2 version of the
# workspace). Puts target/tools/bin on PATH. The install builds under target/tools/build, not
# under the system's temporary directory (which may be small), and removes that build after.
_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_tools="$_root/target/tools"
_iox2_version="$(sed -n 's/^iceoryx2 = "\(.*\)"/\1/p' "$_root/Cargo.toml")"
if ! "$_tools/bin/iox2" --version 2>/dev/null | grep -qx "iox2 $_iox2_version" \
  || [ ! -x "$_tools/bin/iox2-service" ] || [ ! -x "$_tools/bin/iox2-node" ]; then
  echo "installing iceoryx2-cli $_iox2_version into $_tools (cargo install, ~2 min) ..." >&2
  cargo install --quiet --locked --root "$_tools" --target-dir "$_tools/build" \
    iceoryx2-cli --version "$_iox2_version"
  rm -rf "$_tools/build"
fi
export PATH="$_tools/bin:$PATH"
