# Sourced: what the browser test of gait.html (tests/tests/gait_page.rs) needs, installed if
# missing: Debian's chromium (apt-get) and playwright-core from npm into target/node.
_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PLAYWRIGHT_CORE_VERSION=1.66.0
if [ -z "${BIPED_CHROMIUM:-}" ] && [ ! -x /usr/bin/chromium ]; then
  echo "installing chromium (apt-get) ..." >&2
  apt-get update -qq && apt-get install -y -qq chromium >/dev/null
fi
if [ ! -f "$_root/target/node/node_modules/playwright-core/package.json" ] \
  || ! grep -q "\"version\": \"$PLAYWRIGHT_CORE_VERSION\"" \
    "$_root/target/node/node_modules/playwright-core/package.json"; then
  echo "installing playwright-core $PLAYWRIGHT_CORE_VERSION (npm) into target/node ..." >&2
  mkdir -p "$_root/target/node"
  npm install --silent --no-save --no-package-lock --prefix "$_root/target/node" \
    "playwright-core@$PLAYWRIGHT_CORE_VERSION" >/dev/null
fi
