#!/usr/bin/env bash
# Build Lichtblick (the web app) once, for test/test_lichtblick.py: Lichtblick v1.28.1 from a bare git dir of
# github:lichtblick-suite/lichtblick, into a cache directory outside the repository (idempotent).
#
#   bash scripts/build_lichtblick.sh GIT_DIR      # or AP_LICHTBLICK_GIT=GIT_DIR bash scripts/build_lichtblick.sh
#
# Output: $AP_LICHTBLICK_DIR (default ${AP_CACHE:-$HOME/.cache/adaptive_pendulum}/lichtblick)/www, the built app
# (index.html and its bundles), and www/BUILT with the tag and commit. Needs Node >= 20 and npm (Debian's nodejs
# and npm); everything else comes from the npm registry: yarn 4 (its packageManager version, run without corepack's
# download) and the app's dependencies. Five versions that the app's lockfile names are not on the registry; local
# stand-ins made here replace them (see ../doc/live-view.md). ~5 min on 2 cores, ~3.6 GB RAM at peak, ~170 MB out;
# the sources and node_modules (~2 GB) are removed after a successful build (AP_LICHTBLICK_KEEP_SRC=1 keeps them).
# The browser for the test: scripts/setup_viewer_browser.sh.
set -euo pipefail

TAG=v1.28.1
YARN_VERSION=4.17.0
DIR=${AP_LICHTBLICK_DIR:-${AP_CACHE:-$HOME/.cache/adaptive_pendulum}/lichtblick}
GIT=${1:-${AP_LICHTBLICK_GIT:-}}
die() { echo "build_lichtblick: error: $*" >&2; exit 2; }

if [ -f "$DIR/www/BUILT" ] && [ -f "$DIR/www/index.html" ]; then
  echo "build_lichtblick: already built ($(head -1 "$DIR/www/BUILT")): $DIR/www"
  exit 0
fi
[ -n "$GIT" ] || die "give the bare git dir of github:lichtblick-suite/lichtblick (argument or AP_LICHTBLICK_GIT)"
COMMIT=$(git --git-dir="$GIT" rev-parse --verify -q "$TAG^{commit}") || die "$GIT has no tag $TAG"
command -v node >/dev/null && command -v npm >/dev/null || die "needs node (>= 20) and npm: apt-get install nodejs npm"
[ "$(node -p 'process.versions.node.split(".")[0]')" -ge 20 ] || die "needs Node >= 20, found $(node --version)"

SRC=$DIR/src TOOLS=$DIR/tools
mkdir -p "$DIR"
start=$(date +%s)

# 1. The sources of the tag. The stored mirror may lack three binary files the web build does not need.
if [ ! -f "$SRC/.extracted" ]; then
  rm -rf "$SRC" && mkdir -p "$SRC"
  git --git-dir="$GIT" archive "$TAG" -- . ':!e2e/fixtures/assets/demo-shuffled.bag' \
    ':!packages/suite-base/src/test/fixtures/demo-shuffled.bag' \
    ':!packages/suite-desktop/resources/icon/BagIcon.afdesign' 2> >(grep -v '^error: invalid object' >&2) |
    tar -x -C "$SRC"
  echo "$COMMIT" > "$SRC/.extracted"
fi

# 2. yarn 4 from the registry; the repository's .yarn/yarn-wrapper.js loads $COREPACK_ROOT/dist/yarn.js.
if [ ! -f "$TOOLS/node_modules/@yarnpkg/cli-dist/bin/yarn.js" ]; then
  mkdir -p "$TOOLS" && (cd "$TOOLS" && npm install --no-audit --no-fund --silent "@yarnpkg/cli-dist@$YARN_VERSION")
fi
mkdir -p "$TOOLS/corepack/dist"
echo "require('$TOOLS/node_modules/@yarnpkg/cli-dist/bin/yarn.js');" > "$TOOLS/corepack/dist/yarn.js"
export COREPACK_ROOT=$TOOLS/corepack
YARN=(node "$TOOLS/node_modules/@yarnpkg/cli-dist/bin/yarn.js")

# 3. Stand-ins for the five lockfile versions the registry does not have (404):
#    @lichtblick/tsconfig 1.1.2: the registry's 1.0.0 with moduleResolution "bundler" (their only difference);
#    @lichtblick/eslint-plugin 2.0.7: an empty plugin (lint only, not part of the build);
#    @lichtblick/rosbag2 1.0.7, @lichtblick/rosbag2-web 1.0.5, flatbuffers_reflection 1.3.0: the registry's
#    1.0.0, 1.0.0 and 0.0.7 (they read .db3 bags in the app; the WebSocket connection does not use them).
LOCAL=$SRC/.localpkgs
if [ ! -f "$LOCAL/.done" ]; then
  rm -rf "$LOCAL" && mkdir -p "$LOCAL/eslint-plugin" "$LOCAL/pack"
  (cd "$LOCAL/pack" && npm pack --silent @lichtblick/tsconfig@1.0.0 >/dev/null)
  mkdir -p "$LOCAL/tsconfig" && tar -xzf "$LOCAL"/pack/lichtblick-tsconfig-1.0.0.tgz -C "$LOCAL/tsconfig" --strip-components=1
  node - "$LOCAL" <<'EOF'
const fs = require("fs"), path = require("path");
const local = process.argv[2];
const edit = (file, f) => { const j = JSON.parse(fs.readFileSync(file, "utf8")); f(j); fs.writeFileSync(file, JSON.stringify(j, null, 2) + "\n"); };
edit(path.join(local, "tsconfig", "package.json"), (j) => { j.version = "1.1.2"; });
const base = path.join(local, "tsconfig", "base.json");  // JSONC: one line changed
const text = fs.readFileSync(base, "utf8"), changed = text.replace('"moduleResolution": "node"', '"moduleResolution": "bundler"');
if (changed === text) throw new Error(`${base}: no "moduleResolution": "node" to change`);
fs.writeFileSync(base, changed);
fs.writeFileSync(path.join(local, "eslint-plugin", "package.json"),
  JSON.stringify({ name: "@lichtblick/eslint-plugin", version: "2.0.7", main: "index.js" }, null, 2) + "\n");
fs.writeFileSync(path.join(local, "eslint-plugin", "index.js"), "module.exports = { configs: {}, rules: {} };\n");
edit(path.join(local, "..", "package.json"), (j) => Object.assign(j.resolutions, {
  "@lichtblick/tsconfig": "portal:./.localpkgs/tsconfig",
  "@lichtblick/eslint-plugin": "portal:./.localpkgs/eslint-plugin",
  "@lichtblick/rosbag2": "1.0.0", "@lichtblick/rosbag2-web": "1.0.0", "flatbuffers_reflection": "0.0.7",
}));
EOF
  touch "$LOCAL/.done"
fi

# 4. Install (the lockfile changes: not immutable) and build the web app (web/.webpack).
cd "$SRC"
if [ ! -f node_modules/.installed ]; then
  ELECTRON_SKIP_BINARY_DOWNLOAD=1 PUPPETEER_SKIP_DOWNLOAD=1 PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 HUSKY=0 \
    YARN_ENABLE_IMMUTABLE_INSTALLS=false YARN_ENABLE_TELEMETRY=0 nice -n 10 "${YARN[@]}" install
  touch node_modules/.installed
fi
installed=$(date +%s)
YARN_ENABLE_TELEMETRY=0 nice -n 10 "${YARN[@]}" run web:build:prod
[ -f web/.webpack/index.html ] || die "the build wrote no web/.webpack/index.html"
rm -rf "$DIR/www.new" && cp -r web/.webpack "$DIR/www.new"
printf 'lichtblick %s %s\nnode %s yarn %s; built %s; install %ss, build %ss\n' "$TAG" "$COMMIT" "$(node --version)" \
  "$YARN_VERSION" "$(date -u +%FT%TZ)" "$((installed - start))" "$(($(date +%s) - installed))" > "$DIR/www.new/BUILT"
rm -rf "$DIR/www" && mv "$DIR/www.new" "$DIR/www"
cd "$DIR"
[ "${AP_LICHTBLICK_KEEP_SRC:-0}" = 1 ] || rm -rf "$SRC" "$TOOLS"
echo "build_lichtblick: built ($(head -1 "$DIR/www/BUILT"), $(du -sh "$DIR/www" | cut -f1)): $DIR/www"
