#!/usr/bin/env bash
# The browser for test/test_lichtblick.py (idempotent): Debian's chromium and chromium-driver (apt, as root), and
# Selenium (PyPI) in the project's .venv (or $VIRTUAL_ENV). The app itself: scripts/build_lichtblick.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VIRTUAL_ENV:-$PWD/.venv}
[ -x "$VENV/bin/python" ] || { echo "setup_viewer_browser: error: no venv at $VENV (run scripts/setup.sh)" >&2; exit 2; }
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
  SUDO=; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium chromium-driver \
    fonts-dejavu-core >/dev/null
fi
"$VENV/bin/pip" install -q --disable-pip-version-check 'selenium>=4.20' 2>&1 | grep -v '^WARNING: Location' || true
echo "setup_viewer_browser: $(chromium --version 2>/dev/null | head -1), $(chromedriver --version | cut -d' ' -f1-2)," \
  "selenium $("$VENV/bin/python" -c 'import selenium; print(selenium.__version__)') in $VENV"
