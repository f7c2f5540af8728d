#!/usr/bin/env bash
# Builds msgs/tf2_msgs (tf2_msgs/msg/TFMessage, the type of /tf and /tf_static) with the
# ament_cmake and rosidl wheels of requirements.txt and installs it into the Python
# environment of PYTHON (default python3; `make` passes .venv/bin/python), laid out as the
# ros-jazzy wheels are: the module in site-packages, the libraries in <prefix>/lib (the
# wheels' bootstrapper puts that folder on LD_LIBRARY_PATH), share/ and the ament index.
# Does nothing when tf2_msgs is importable already (a ROS install, or built before from this
# same message) or when /opt/ros/jazzy has it. Needs a C and C++ compiler
# (scripts/system_deps.sh).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
src=$root/msgs/tf2_msgs
py=${1:-python3}
command -v "$py" >/dev/null || { echo "build_tf2_msgs: no Python interpreter $py" >&2; exit 1; }

# Where an importable tf2_msgs comes from, if one does: "ours" when it was built into this
# environment from the same TFMessage.msg, "stale" from another one (it is rebuilt), "other
# <path>" for a copy from elsewhere, empty when there is none.
found=$("$py" - "$src/msg/TFMessage.msg" <<'EOF'
import filecmp, pathlib, sys
try:
    import tf2_msgs.msg
except ImportError:
    raise SystemExit(0)
prefix = pathlib.Path(sys.prefix).resolve()
msg = prefix / "share" / "tf2_msgs" / "msg" / "TFMessage.msg"
here = pathlib.Path(tf2_msgs.__file__).resolve().is_relative_to(prefix)
same = msg.exists() and filecmp.cmp(msg, sys.argv[1], shallow=False)
print(("ours" if same else "stale") if here else f"other {tf2_msgs.__file__}")
EOF
)
case $found in
  ours) echo "build_tf2_msgs: tf2_msgs is built already"; exit 0 ;;
  other*) echo "build_tf2_msgs: using the tf2_msgs at ${found#other }"; exit 0 ;;
esac
if [ -d /opt/ros/jazzy/share/tf2_msgs ]; then
  echo "build_tf2_msgs: /opt/ros/jazzy has tf2_msgs: source /opt/ros/jazzy/setup.bash before starting the nodes"
  exit 0
fi

prefix=$("$py" -c 'import sys; print(sys.prefix if sys.prefix != sys.base_prefix else "")')
if [ -z "$prefix" ]; then
  echo "build_tf2_msgs: $py is not in a virtual environment; tf2_msgs installs into one" >&2
  exit 1
fi
bin=$prefix/bin
for need in bin/cmake share/rosidl_default_generators share/ament_cmake_ros; do
  [ -e "$prefix/$need" ] || { echo "build_tf2_msgs: $prefix/$need is missing: pip install -r requirements.txt first" >&2; exit 1; }
done
for cc in cc c++; do
  command -v $cc >/dev/null || { echo "build_tf2_msgs: no $cc compiler: bash scripts/system_deps.sh (as root)" >&2; exit 1; }
done

build=$(mktemp -d)
trap 'rm -rf "$build"' EXIT
log=$build/build.log
# RPATH: the module's extensions (site-packages/tf2_msgs) and libraries (lib) find each other
# without relying on LD_LIBRARY_PATH.
if ! PATH=$bin:$PATH "$bin/cmake" -S "$src" -B "$build" -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
  -DCMAKE_INSTALL_PREFIX="$prefix" -DCMAKE_PREFIX_PATH="$prefix" -DPython3_EXECUTABLE="$bin/python" \
  -DCMAKE_INSTALL_RPATH='$ORIGIN;$ORIGIN/../../..' >"$log" 2>&1 \
  || ! PATH=$bin:$PATH "$bin/cmake" --build "$build" -j "$(nproc)" >>"$log" 2>&1 \
  || ! "$bin/cmake" --install "$build" >>"$log" 2>&1; then
  tail -n 40 "$log" >&2
  echo "build_tf2_msgs: building tf2_msgs failed (the log's end is above)" >&2
  exit 1
fi
"$bin/python" -c 'from tf2_msgs.msg import TFMessage; TFMessage()' \
  || { echo "build_tf2_msgs: tf2_msgs was installed into $prefix but does not import" >&2; exit 1; }
echo "build_tf2_msgs: built and installed tf2_msgs into $prefix"
