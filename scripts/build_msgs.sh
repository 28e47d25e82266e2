#!/usr/bin/env bash
# Generates ROS 2 interface packages that PyPI has no wheel of (tf2_msgs, control_msgs) with
# rosidl and installs them into the active venv, for machines with no system ROS. Each package's
# sources are under scripts/interfaces/PKG/ (package.xml, CMakeLists.txt, msg/, action/), the
# interface files as upstream ships them, so the type hashes (RIHS01) are upstream's.
#
# Usage: source scripts/env.sh && scripts/build_msgs.sh [--force] [PKG ...]
#        (default: every package under scripts/interfaces/)
#
# It installs into the venv prefix itself, like the ros-jazzy-* wheels do: the Python package
# lands in site-packages, the libraries in $VIRTUAL_ENV/lib (put on LD_LIBRARY_PATH by
# ros-wheels-bootstrapper), the interface files and the ament index entry in $VIRTUAL_ENV/share
# (found with AMENT_PREFIX_PATH=$VIRTUAL_ENV, which env.sh sets). So env.sh's exports are all that
# is needed afterwards.
#
# Idempotent: a package whose every interface already imports and serializes (from a system ROS,
# or from an earlier run) is left alone; --force rebuilds. Needs pip (the pinned wheels of
# requirements-msgs-build.txt) and a C/C++ compiler with the Python headers (installed with
# apt-get if missing and this runs as root).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
interfaces="$root/scripts/interfaces"
log() { echo "build_msgs: $*" >&2; }
work=""
die() {
  echo "build_msgs: ERROR: $*" >&2
  [ -z "$work" ] || echo "build_msgs: the sources and build logs are kept in $work" >&2
  exit 1
}

force=0
packages=()
for arg in "$@"; do
  case "$arg" in
    --force) force=1 ;;
    -h | --help)
      sed -n '2,19p' "$0"
      exit 0
      ;;
    -*) die "unknown option '$arg' (usage: $0 [--force] [PKG ...])" ;;
    *)
      [ -f "$interfaces/$arg/package.xml" ] ||
        die "unknown package '$arg': allowed: $(ls "$interfaces" | grep -v '\.cmake$' | tr '\n' ' ')"
      packages+=("$arg")
      ;;
  esac
done
if [ ${#packages[@]} = 0 ]; then
  for dir in "$interfaces"/*/; do packages+=("$(basename "$dir")"); done
fi

[ -n "${VIRTUAL_ENV:-}" ] || die "no active venv: run 'source scripts/env.sh' (or activate a venv) first"
py="$VIRTUAL_ENV/bin/python"
[ -x "$py" ] || die "$py not found: VIRTUAL_ENV=$VIRTUAL_ENV is not a venv"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export PYTHONWARNINGS=${PYTHONWARNINGS:-ignore::DeprecationWarning:lark.utils}

# The check of a package: every interface class imports and its C type support loads
# (serialize_message needs both); an action's goal, result and feedback each.
check_py() {
  local pkg=$1 src="$interfaces/$1" lines=() f name
  lines+=('from rclpy.serialization import serialize_message')
  for f in "$src"/msg/*.msg; do
    [ -e "$f" ] || continue
    name=$(basename "$f" .msg)
    lines+=("from $pkg.msg import $name" "serialize_message($name())")
  done
  for f in "$src"/action/*.action; do
    [ -e "$f" ] || continue
    name=$(basename "$f" .action)
    lines+=("from $pkg.action import $name")
    lines+=("for part in ($name.Goal, $name.Result, $name.Feedback): serialize_message(part())")
  done
  printf '%s\n' "${lines[@]}"
}
works() { "$py" -c "$(check_py "$1")" >/dev/null 2>&1; }

todo=()
for pkg in "${packages[@]}"; do
  if [ "$force" = 0 ] && works "$pkg"; then
    log "$pkg already works in $VIRTUAL_ENV: nothing to do (--force rebuilds)"
  else
    todo+=("$pkg")
  fi
done
[ ${#todo[@]} -gt 0 ] || exit 0

# One build at a time per venv.
exec 9>"$VIRTUAL_ENV/.build_msgs.lock"
flock 9 || die "could not lock $VIRTUAL_ENV/.build_msgs.lock"

# The message wheels this builds on must be there (requirements-ros-wheels.txt).
"$py" -c 'import rclpy, geometry_msgs.msg' >/dev/null 2>&1 ||
  die "rclpy or geometry_msgs does not import in $VIRTUAL_ENV: run scripts/bootstrap.sh (or 'pip install -r requirements-ros-wheels.txt') first. Error: $("$py" -c 'import rclpy, geometry_msgs.msg' 2>&1 | tail -1)"

# A C/C++ compiler and Python.h: on this kind of machine they are there; otherwise apt-get them.
include_dir=$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
need_apt=()
command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || need_apt+=(gcc)
command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1 || need_apt+=(g++)
[ -f "$include_dir/Python.h" ] || need_apt+=(python3-dev)
if [ ${#need_apt[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    log "installing with apt-get: ${need_apt[*]}"
    apt-get update -qq || die "apt-get update failed"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need_apt[@]}" ||
      die "apt-get install ${need_apt[*]} failed"
  else
    die "missing ${need_apt[*]} (a C/C++ compiler or $include_dir/Python.h); install them (Debian: apt-get install ${need_apt[*]})"
  fi
  [ -f "$include_dir/Python.h" ] ||
    die "$include_dir/Python.h is still missing: this interpreter's headers are not from Debian's python3-dev; install the headers for $("$py" -c 'import sys; print(sys.executable, sys.version.split()[0])')"
fi

log "installing the build wheels (requirements-msgs-build.txt)"
# (without the warnings a machine-wide pip.conf raises about absent local indexes, as bootstrap)
if ! "$py" -m pip install -q --disable-pip-version-check -r "$root/requirements-msgs-build.txt" \
    2>&1 | { grep -v "^WARNING: Location '.*' is ignored" || true; }; then
  die "pip install -r $root/requirements-msgs-build.txt failed"
fi
for tool in cmake ninja; do
  [ -x "$VIRTUAL_ENV/bin/$tool" ] || die "$VIRTUAL_ENV/bin/$tool is missing after pip install"
done
"$py" -c 'import catkin_pkg, ament_package, numpy' 2>/dev/null ||
  die "catkin_pkg, ament_package or numpy does not import in $VIRTUAL_ENV"

build_one() {
  local pkg=$1 src="$interfaces/$1" deps dep build stage start
  # Every <depend> of the package must be in the venv as a wheel's cmake package.
  deps=$(sed -n 's|.*<depend>\(.*\)</depend>.*|\1|p' "$src/package.xml")
  for dep in $deps; do
    [ -f "$VIRTUAL_ENV/share/$dep/cmake/${dep}Config.cmake" ] ||
      die "$VIRTUAL_ENV/share/$dep/cmake/${dep}Config.cmake is missing: $pkg builds against the ros-jazzy-* wheels in the venv (requirements-ros-wheels.txt; with a system ROS, install ros-jazzy-${pkg//_/-} instead)"
  done
  work=$(mktemp -d "${TMPDIR:-/tmp}/build_msgs_$pkg.XXXXXX")
  build="$work/build"
  stage="$work/stage"
  mkdir -p "$build"
  start=$(date +%s)
  log "$pkg: configuring in $build"
  if ! (cd "$build" && "$VIRTUAL_ENV/bin/cmake" "$src" -G Ninja \
    -DCMAKE_MAKE_PROGRAM="$VIRTUAL_ENV/bin/ninja" \
    -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_INSTALL_PREFIX="$VIRTUAL_ENV" \
    -DCMAKE_PREFIX_PATH="$VIRTUAL_ENV" \
    -DCRANE_SIM_INTERFACES="$interfaces" \
    -DBUILD_TESTING=OFF \
    -DPython3_EXECUTABLE="$py") >"$build/configure.log" 2>&1; then
    tail -n 60 "$build/configure.log" >&2
    die "$pkg: cmake configure failed (output above)"
  fi
  log "$pkg: building"
  if ! "$VIRTUAL_ENV/bin/ninja" -C "$build" >"$build/build.log" 2>&1; then
    tail -n 60 "$build/build.log" >&2
    die "$pkg: build failed (output above)"
  fi
  # Install into a staging copy first, so that a failure leaves the venv as it was.
  if ! DESTDIR="$stage" "$VIRTUAL_ENV/bin/ninja" -C "$build" install >"$build/install.log" 2>&1; then
    tail -n 40 "$build/install.log" >&2
    die "$pkg: install failed (output above)"
  fi
  [ -d "$stage$VIRTUAL_ENV" ] || die "$pkg: the install staged nothing under $stage$VIRTUAL_ENV"
  cp -a "$stage$VIRTUAL_ENV/." "$VIRTUAL_ENV/" || die "copying the staged install into $VIRTUAL_ENV failed"
  # The list of installed files, for removal: xargs rm -f < $VIRTUAL_ENV/share/PKG/install_manifest.txt
  cp "$build/install_manifest.txt" "$VIRTUAL_ENV/share/$pkg/install_manifest.txt"
  echo "$VIRTUAL_ENV/share/$pkg/install_manifest.txt" >>"$VIRTUAL_ENV/share/$pkg/install_manifest.txt"
  if ! "$py" -c "$(check_py "$pkg")"; then
    die "$pkg was installed into $VIRTUAL_ENV but importing and serializing its interfaces fails (error above)"
  fi
  rm -rf "$work"
  work=""
  log "$pkg built and installed into $VIRTUAL_ENV in $(($(date +%s) - start)) s"
}

for pkg in "${todo[@]}"; do
  if [ "$force" = 0 ] && works "$pkg"; then
    log "$pkg was built by a concurrent run: nothing to do"
    continue
  fi
  build_one "$pkg"
done
