#!/usr/bin/env bash
# Build DDS Security for the PyPI wheels (#22): Fast DDS with SECURITY=ON and the matching rmw_fastrtps, plus sros2
# for keystores, into a cache directory outside the repository. Test tooling: CI does not build it; the tests that
# need it (test/test_secure.py through test/support/secure_env.py) find it and skip with one line when it is absent.
#
# usage: scripts/build_secure.sh [--fastdds SRC] [--rmw SRC] [--sros2 SRC] [--venv V] [--out DIR]
#   SRC is a bare git dir (what the search tool's `fetch` returns: github:eProsima/Fast-DDS, github:ros2/rmw_fastrtps,
#   github:ros2/sros2) or an unpacked source folder; or set AP_FASTDDS_SRC, AP_RMW_SRC, AP_SROS2_SRC. The defaults are
#   /work/.mirror/<owner>+<repo>/repo when they exist.
#   V: the venv with the ROS 2 Jazzy wheels to build against and to run with (default: $VIRTUAL_ENV, else the
#   repository's .venv). DIR: where the build goes (default $AP_SECURE_DIR, else
#   ${AP_CACHE:-$HOME/.cache/adaptive_pendulum}/secure).
# Refs: Fast DDS v2.14.5 (the wheels' fastrtps version), rmw_fastrtps jazzy, sros2 0.13.0 (AP_*_REF override them).
# What it leaves in DIR:
#   fastdds/  Fast DDS install (libfastrtps.so.2.14.5 with the security plugins)
#   rmw/      rmw_fastrtps_shared_cpp + rmw_fastrtps_cpp built against it
#   python/   sros2 0.13.0, cryptography<46, lxml (pip --prefix: add python/lib/python3.X/site-packages to PYTHONPATH
#             and python to AMENT_PREFIX_PATH; sros2 imports rclpy, so run it with V's python)
#   tools/    ament_cmake & co. (pip --prefix; build-time only)
#   BUILD     what was built: refs, commits, the wheels' versions, the date; its presence means "done"
# Idempotent: with DIR/BUILD present it prints DIR and returns at once (--force rebuilds). Needs cmake, ninja, a C++
# compiler and libssl-dev libtinyxml2-dev libasio-dev (apt-get install -y ...). About 6 minutes on 2 cores.
set -euo pipefail
shopt -s inherit_errexit
HERE="$(cd "$(dirname "$0")/.." && pwd)"
mirror() { [ -d "/work/.mirror/$1/repo" ] && echo "/work/.mirror/$1/repo" || true; }
FASTDDS_SRC="${AP_FASTDDS_SRC:-$(mirror eProsima+Fast-DDS)}"
RMW_SRC="${AP_RMW_SRC:-$(mirror ros2+rmw_fastrtps)}"
SROS2_SRC="${AP_SROS2_SRC:-$(mirror ros2+sros2)}"
FASTDDS_REF="${AP_FASTDDS_REF:-v2.14.5}"
RMW_REF="${AP_RMW_REF:-jazzy}"
SROS2_REF="${AP_SROS2_REF:-0.13.0}"
V="${VIRTUAL_ENV:-$HERE/.venv}"
W="${AP_SECURE_DIR:-${AP_CACHE:-$HOME/.cache/adaptive_pendulum}/secure}"
JOBS="${AP_JOBS:-2}"
FORCE=0
usage() { sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit "${1:-0}"; }
while [ $# -gt 0 ]; do
  case "$1" in
    --fastdds) FASTDDS_SRC="$2"; shift 2 ;;
    --rmw) RMW_SRC="$2"; shift 2 ;;
    --sros2) SROS2_SRC="$2"; shift 2 ;;
    --venv) V="$2"; shift 2 ;;
    --out) W="$2"; shift 2 ;;
    --force) FORCE=1; shift ;;
    -h|--help) usage 0 ;;
    *) echo "build_secure.sh: unknown argument $1 (--help)" >&2; exit 2 ;;
  esac
done
fail() { echo "build_secure.sh: $*" >&2; exit 2; }

if [ -f "$W/BUILD" ] && [ "$FORCE" = 0 ]; then
  echo "secure build present: $W (scripts/build_secure.sh --force rebuilds)"
  exit 0
fi
[ -x "$V/bin/python" ] || fail "no venv with the ROS wheels at $V (bash scripts/setup.sh, or --venv V)"
PY="$V/bin/python"
PYVER="$("$PY" -c 'import sys; print(f"python{sys.version_info[0]}.{sys.version_info[1]}")')"
for t in cmake ninja c++; do command -v "$t" >/dev/null || fail "$t not found (apt-get install -y cmake ninja-build g++)"; done
for h in /usr/include/openssl/ssl.h /usr/include/tinyxml2.h /usr/include/asio.hpp; do
  [ -f "$h" ] || fail "$h missing (apt-get install -y libssl-dev libtinyxml2-dev libasio-dev)"
done

# unpack REF of SRC (bare git dir or folder) into DEST; prints the commit (or "folder")
unpack() {
  local src="$1" ref="$2" dest="$3"; shift 3
  [ -n "$src" ] && [ -e "$src" ] || fail "no source for $dest (give it: --fastdds/--rmw/--sros2 or AP_*_SRC; fetch github:...)"
  rm -rf "$dest"; mkdir -p "$dest"
  if [ -f "$src/HEAD" ] && [ -d "$src/objects" ]; then  # a (bare) git dir
    git --git-dir="$src" rev-parse --verify -q "$ref^{commit}" >/dev/null || fail "$src has no $ref"
    # through a scratch index, not `git archive`: it reads every blob of the tree, even an excluded one, and the
    # stored Fast DDS lacks one (sqlite3.c)
    local idx; idx="$(mktemp)"; rm -f "$idx"
    GIT_INDEX_FILE="$idx" git --git-dir="$src" read-tree "$ref"
    [ $# -eq 0 ] || GIT_INDEX_FILE="$idx" git --git-dir="$src" update-index --force-remove -- "$@"
    GIT_INDEX_FILE="$idx" git --git-dir="$src" --work-tree="$dest" checkout-index -a -f --prefix="$dest/" \
      || { rm -f "$idx"; fail "cannot unpack $ref of $src"; }
    rm -f "$idx"
    git --git-dir="$src" rev-parse "$ref^{commit}"
  else
    cp -a "$src/." "$dest/"
    echo folder
  fi
}

mkdir -p "$W"
LOG="$W/build.log"
: > "$LOG"
echo "building DDS Security into $W (log: $LOG)"
T0=$(date +%s)
rm -rf "$W/src" "$W/build" "$W/fastdds" "$W/rmw" "$W/python" "$W/tools" "$W/stub"

# 1. Fast DDS with security. The stored copy lacks the sqlite3.c blob: exclude it and build without SQLite (test/ is
#    kept: CMakeLists adds it unconditionally).
FASTDDS_COMMIT=$(unpack "$FASTDDS_SRC" "$FASTDDS_REF" "$W/src/Fast-DDS" src/cpp/rtps/persistence/sqlite3.c)
echo "[1/3] Fast DDS $FASTDDS_REF ($FASTDDS_COMMIT)"
cmake -S "$W/src/Fast-DDS" -B "$W/build/fastdds" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSECURITY=ON \
  -DSQLITE3_SUPPORT=OFF -DCOMPILE_EXAMPLES=OFF -DCOMPILE_TOOLS=OFF -DBUILD_TESTING=OFF -DCMAKE_PREFIX_PATH="$V" \
  -DCMAKE_INSTALL_PREFIX="$W/fastdds" >>"$LOG" 2>&1 || fail "Fast DDS configure failed (see $LOG)"
nice -n 10 ninja -C "$W/build/fastdds" -j"$JOBS" install >>"$LOG" 2>&1 || fail "Fast DDS build failed (see $LOG)"
T1=$(date +%s)

# 2. rmw_fastrtps_shared_cpp, then rmw_fastrtps_cpp, against it (HAVE_SECURITY changes Fast DDS's public headers:
#    the wheel's rmw does not work with it). ament_cmake & co. go to tools/, not into the venv.
"$PY" -m pip install -q --disable-pip-version-check --prefix "$W/tools" ros-jazzy-ament-cmake \
  ros-jazzy-ament-cmake-ros ros-jazzy-ament-package catkin-pkg \
  ros-jazzy-ament-cmake-{gmock,gtest,pytest,include-directories,export-targets,export-interfaces,export-link-flags,export-definitions,libraries,target-dependencies,version,gen-version-h,python} \
  >>"$LOG" 2>&1 || fail "pip install of the ament_cmake wheels failed (see $LOG)"
TOOLS_SP="$W/tools/lib/$PYVER/site-packages"
mkdir -p "$W/stub" && touch "$W/stub/liblttng-ust.so"  # the tracetools wheel names lttng-ust
RMW_COMMIT=$(unpack "$RMW_SRC" "$RMW_REF" "$W/src/rmw_fastrtps")
echo "[2/3] rmw_fastrtps $RMW_REF ($RMW_COMMIT)"
for p in rmw_fastrtps_shared_cpp rmw_fastrtps_cpp; do
  # -I first: else the wheel's non-secure Fast DDS headers win
  AMENT_PREFIX_PATH="$W/tools:$V" PYTHONPATH="$TOOLS_SP${PYTHONPATH:+:$PYTHONPATH}" \
    cmake -S "$W/src/rmw_fastrtps/$p" -B "$W/build/$p" -G Ninja -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
    -DCMAKE_PREFIX_PATH="$W/rmw;$W/fastdds;$W/tools;$V" -DCMAKE_INSTALL_PREFIX="$W/rmw" -DPython3_EXECUTABLE="$PY" \
    -DCMAKE_CXX_FLAGS="-I$W/fastdds/include" -DCMAKE_SHARED_LINKER_FLAGS="-L$W/stub -Wl,--as-needed" \
    >>"$LOG" 2>&1 || fail "$p configure failed (see $LOG)"
  AMENT_PREFIX_PATH="$W/tools:$V" PYTHONPATH="$TOOLS_SP${PYTHONPATH:+:$PYTHONPATH}" \
    nice -n 10 ninja -C "$W/build/$p" -j"$JOBS" install >>"$LOG" 2>&1 || fail "$p build failed (see $LOG)"
done
T2=$(date +%s)

# 3. sros2 (its Python API makes keystores; the `ros2 security` verbs would also need ros2cli)
SROS2_COMMIT=$(unpack "$SROS2_SRC" "$SROS2_REF" "$W/src/sros2")
echo "[3/3] sros2 $SROS2_REF ($SROS2_COMMIT)"
"$PY" -m pip install -q --disable-pip-version-check --prefix "$W/python" --ignore-installed 'cryptography<46' lxml \
  >>"$LOG" 2>&1 || fail "pip install of cryptography, lxml failed (see $LOG)"
"$PY" -m pip install -q --disable-pip-version-check --prefix "$W/python" --no-deps "$W/src/sros2/sros2" \
  >>"$LOG" 2>&1 || fail "pip install of sros2 failed (see $LOG)"
PYTHONPATH="$W/python/lib/$PYVER/site-packages" AMENT_PREFIX_PATH="$W/python:$V" \
  "$PY" -c 'import sros2.api._artifact_generation' >>"$LOG" 2>&1 || fail "sros2 does not import (see $LOG)"

# what was built; written last: its presence means the build is complete
wheel() { "$PY" -m pip show "$1" 2>/dev/null | sed -n 's/^Version: //p'; }
cat > "$W/BUILD.tmp" <<EOF
date: $(date -u +%Y-%m-%dT%H:%M:%SZ)
fastdds: $FASTDDS_REF $FASTDDS_COMMIT (SECURITY=ON, SQLITE3_SUPPORT=OFF), $((T1 - T0)) s
rmw_fastrtps: $RMW_REF $RMW_COMMIT, $((T2 - T1)) s
sros2: $SROS2_REF $SROS2_COMMIT, cryptography $(PYTHONPATH="$W/python/lib/$PYVER/site-packages" "$PY" -c 'import cryptography; print(cryptography.__version__)')
python: $PYVER
venv: $V
wheels: fastrtps $(wheel ros-fastrtps), fastcdr $(wheel ros-fastcdr), rmw-fastrtps-cpp $(wheel ros-rmw-fastrtps-cpp), rclpy $(wheel ros-rclpy)
EOF
mv "$W/BUILD.tmp" "$W/BUILD"
rm -rf "$W/build" "$W/src"  # sources and objects are not needed to run (about 1 GB)
echo "secure build done in $(( $(date +%s) - T0 )) s: $W"
cat "$W/BUILD"
