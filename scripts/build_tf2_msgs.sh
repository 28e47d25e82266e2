#!/usr/bin/env bash
# Generates the tf2_msgs interface package (msg/TFMessage, msg/TF2Error) with rosidl and installs
# it into the active venv, for machines with no system ROS: PyPI has no tf2_msgs wheel.
#
# Usage: source scripts/env.sh && scripts/build_tf2_msgs.sh [--force]
#
# It installs into the venv prefix itself, like the ros-jazzy-* wheels do: the Python package
# lands in site-packages, the libraries in $VIRTUAL_ENV/lib (put on LD_LIBRARY_PATH by
# ros-wheels-bootstrapper), the .msg/.idl files and the ament index entry in $VIRTUAL_ENV/share
# (found with AMENT_PREFIX_PATH=$VIRTUAL_ENV, which env.sh sets). So env.sh's exports are all that
# is needed afterwards. The srv/action files upstream tf2_msgs ships are not built.
#
# Idempotent: does nothing if tf2_msgs.msg.TFMessage already imports and serializes (e.g. from a
# system ROS, or from an earlier run); --force rebuilds. Needs pip (the pinned wheels of
# requirements-tf2-build.txt) and a C/C++ compiler with the Python headers (installed with apt-get
# if missing and this runs as root).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
log() { echo "build_tf2_msgs: $*" >&2; }
work=""
die() {
  echo "build_tf2_msgs: ERROR: $*" >&2
  [ -z "$work" ] || echo "build_tf2_msgs: the sources and build logs are kept in $work" >&2
  exit 1
}

force=0
case "${1:-}" in
  "") ;;
  --force) force=1 ;;
  -h | --help)
    sed -n '2,16p' "$0"
    exit 0
    ;;
  *) die "unknown argument '$1' (usage: $0 [--force])" ;;
esac

[ -n "${VIRTUAL_ENV:-}" ] || die "no active venv: run 'source scripts/env.sh' (or activate a venv) first"
py="$VIRTUAL_ENV/bin/python"
[ -x "$py" ] || die "$py not found: VIRTUAL_ENV=$VIRTUAL_ENV is not a venv"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export PYTHONWARNINGS=${PYTHONWARNINGS:-ignore::DeprecationWarning:lark.utils}

# The check: the class imports and its C type support loads (serialize_message needs both).
check_py='
from rclpy.serialization import serialize_message
from tf2_msgs.msg import TFMessage
serialize_message(TFMessage())
'
works() { "$py" -c "$check_py" >/dev/null 2>&1; }

if [ "$force" = 0 ] && works; then
  log "tf2_msgs already works in $VIRTUAL_ENV: nothing to do (--force rebuilds)"
  exit 0
fi

# One build at a time per venv.
exec 9>"$VIRTUAL_ENV/.build_tf2_msgs.lock"
flock 9 || die "could not lock $VIRTUAL_ENV/.build_tf2_msgs.lock"
if [ "$force" = 0 ] && works; then
  log "tf2_msgs was built by a concurrent run: nothing to do"
  exit 0
fi

# The message wheels this builds on must be there (requirements-ros-wheels.txt).
"$py" -c 'import rclpy, geometry_msgs.msg' >/dev/null 2>&1 ||
  die "rclpy or geometry_msgs does not import in $VIRTUAL_ENV: run scripts/bootstrap.sh (or 'pip install -r requirements-ros-wheels.txt') first. Error: $("$py" -c 'import rclpy, geometry_msgs.msg' 2>&1 | tail -1)"
for pkg in builtin_interfaces std_msgs geometry_msgs; do
  [ -f "$VIRTUAL_ENV/share/$pkg/cmake/${pkg}Config.cmake" ] ||
    die "$VIRTUAL_ENV/share/$pkg/cmake/${pkg}Config.cmake is missing: this script builds against the ros-jazzy-* wheels in the venv (with a system ROS, install ros-jazzy-tf2-msgs instead)"
done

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

log "installing the build wheels (requirements-tf2-build.txt)"
"$py" -m pip install -q --disable-pip-version-check -r "$root/requirements-tf2-build.txt" ||
  die "pip install -r $root/requirements-tf2-build.txt failed"
for tool in cmake ninja; do
  [ -x "$VIRTUAL_ENV/bin/$tool" ] || die "$VIRTUAL_ENV/bin/$tool is missing after pip install"
done
"$py" -c 'import catkin_pkg, ament_package, numpy' 2>/dev/null ||
  die "catkin_pkg, ament_package or numpy does not import in $VIRTUAL_ENV"

work=$(mktemp -d "${TMPDIR:-/tmp}/build_tf2_msgs.XXXXXX")
src="$work/src/tf2_msgs"
mkdir -p "$src/msg"

# The package, as upstream tf2_msgs (ros2/geometry2, Jazzy) defines its messages; the type
# hashes (RIHS01) are the same as upstream's.
cat >"$src/package.xml" <<'EOF'
<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.0</version>
  <description>tf2_msgs messages (TFMessage, TF2Error), generated by crane_sim's scripts/build_tf2_msgs.sh.</description>
  <maintainer email="crane_sim@example.com">crane_sim</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
EOF
cat >"$src/msg/TFMessage.msg" <<'EOF'
geometry_msgs/TransformStamped[] transforms
EOF
cat >"$src/msg/TF2Error.msg" <<'EOF'
uint8 NO_ERRORS = 0
uint8 LOOKUP_ERROR = 1
uint8 CONNECTIVITY_ERROR = 2
uint8 EXTRAPOLATION_ERROR = 3
uint8 INVALID_ARGUMENT_ERROR = 4
uint8 TIMEOUT_ERROR = 5
uint8 TRANSFORM_ERROR = 6

uint8 error
string error_string
EOF
cat >"$src/CMakeLists.txt" <<'EOF'
cmake_minimum_required(VERSION 3.21)
project(tf2_msgs)
if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs
)
ament_export_dependencies(rosidl_default_runtime)
ament_package()

# The ros-jazzy-* wheels were built in a manylinux container, and their exported
# <pkg>__rosidl_generator_py targets name that container's Python and NumPy include
# directories (/opt/python/cpXY-cpXY/...). They do not exist here, and CMake refuses to
# generate a target that links them. The generated extension adds this interpreter's own
# Python and NumPy include directories itself, so the non-existent entries are dropped
# (from the imported targets in this build only; the wheels' files are not touched).
get_directory_property(_imported IMPORTED_TARGETS)
foreach(_t IN LISTS _imported)
  get_target_property(_dirs ${_t} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_kept "")
  set(_dropped "")
  foreach(_d IN LISTS _dirs)
    if(_d MATCHES "^\\$<" OR EXISTS "${_d}")
      list(APPEND _kept "${_d}")
    else()
      list(APPEND _dropped "${_d}")
    endif()
  endforeach()
  if(_dropped)
    message(STATUS "tf2_msgs: dropping non-existent include dirs of ${_t}: ${_dropped}")
    set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()
EOF

build="$work/build"
stage="$work/stage"
mkdir -p "$build"
start=$(date +%s)
log "configuring in $build"
if ! (cd "$build" && "$VIRTUAL_ENV/bin/cmake" "$src" -G Ninja \
  -DCMAKE_MAKE_PROGRAM="$VIRTUAL_ENV/bin/ninja" \
  -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_INSTALL_PREFIX="$VIRTUAL_ENV" \
  -DCMAKE_PREFIX_PATH="$VIRTUAL_ENV" \
  -DBUILD_TESTING=OFF \
  -DPython3_EXECUTABLE="$py") >"$build/configure.log" 2>&1; then
  tail -n 60 "$build/configure.log" >&2
  die "cmake configure failed (output above)"
fi
log "building"
if ! "$VIRTUAL_ENV/bin/ninja" -C "$build" >"$build/build.log" 2>&1; then
  tail -n 60 "$build/build.log" >&2
  die "build failed (output above)"
fi
# Install into a staging copy first, so that a failure leaves the venv as it was.
if ! DESTDIR="$stage" "$VIRTUAL_ENV/bin/ninja" -C "$build" install >"$build/install.log" 2>&1; then
  tail -n 40 "$build/install.log" >&2
  die "install failed (output above)"
fi
[ -d "$stage$VIRTUAL_ENV" ] || die "the install staged nothing under $stage$VIRTUAL_ENV"
cp -a "$stage$VIRTUAL_ENV/." "$VIRTUAL_ENV/" || die "copying the staged install into $VIRTUAL_ENV failed"
# The list of installed files, for removal: xargs rm -f < $VIRTUAL_ENV/share/tf2_msgs/install_manifest.txt
cp "$build/install_manifest.txt" "$VIRTUAL_ENV/share/tf2_msgs/install_manifest.txt"
echo "$VIRTUAL_ENV/share/tf2_msgs/install_manifest.txt" >>"$VIRTUAL_ENV/share/tf2_msgs/install_manifest.txt"

if ! "$py" -c "$check_py"; then
  die "tf2_msgs was installed into $VIRTUAL_ENV but 'from tf2_msgs.msg import TFMessage' + serialize_message fails (error above)"
fi
rm -rf "$work"
log "tf2_msgs built and installed into $VIRTUAL_ENV in $(($(date +%s) - start)) s"
