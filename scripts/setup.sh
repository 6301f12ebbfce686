#!/usr/bin/env bash
# Idempotent set-up of the BRUCE walking stack:
#   1. .venv with the pinned dependencies (requirements.txt)
#   2. bruce_msgs built with ament_cmake/rosidl and installed into the venv prefix
#   2b. tf2_msgs (TFMessage only: the wheels have no tf2_msgs) built and installed the same way
#   3. the Python packages installed into the venv (editable)
# Each step is skipped when its inputs have not changed (stamps in .venv/.bruce-stamps).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${BRUCE_VENV:-$ROOT/.venv}"
STAMPS="$VENV/.bruce-stamps"
PYTHON="${PYTHON:-python3}"
PY_PACKAGES=(bruce_common bruce_description bruce_sim bruce_estimator bruce_planner bruce_wbc bruce_bear_driver bruce_sysid bruce_tools
  bruce_bringup bruce_experiments bruce_viz)

say() { printf '[setup %5ss] %s\n' "$SECONDS" "$*"; }
hash_of() { cat "$@" 2>/dev/null | sha256sum | cut -d' ' -f1; }
fresh() { [ -f "$STAMPS/$1" ] && [ "$(cat "$STAMPS/$1")" = "$2" ]; }
stamp() { mkdir -p "$STAMPS"; echo "$2" > "$STAMPS/$1"; }

if [ ! -x "$VENV/bin/python" ]; then
  say "creating venv $VENV"
  "$PYTHON" -m venv "$VENV"
fi

req_hash=$(hash_of "$ROOT/requirements.txt")
if ! fresh requirements "$req_hash"; then
  say "installing pinned dependencies (about a minute from scratch)"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet --progress-bar off -r "$ROOT/requirements.txt"
  stamp requirements "$req_hash"
  rm -f "$STAMPS/msgs" "$STAMPS/tf2_msgs"  # rebuild the interfaces against the new wheels
fi

msgs_hash=$(hash_of "$ROOT"/bruce_msgs/CMakeLists.txt "$ROOT"/bruce_msgs/package.xml \
  "$ROOT"/bruce_msgs/cmake/*.cmake "$ROOT"/bruce_msgs/msg/*.msg "$ROOT"/bruce_msgs/srv/*.srv)
if ! fresh msgs "$msgs_hash"; then
  say "building bruce_msgs (ament_cmake + rosidl, about 30 s)"
  build="$VENV/build/bruce_msgs"
  rm -rf "$build"; mkdir -p "$build"
  export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV"
  cmake -S "$ROOT/bruce_msgs" -B "$build" -DCMAKE_INSTALL_PREFIX="$VENV" \
    -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF \
    -DCMAKE_PROJECT_INCLUDE="$ROOT/bruce_msgs/cmake/fix_wheel_include_dirs.cmake" \
    > "$build/configure.log" 2>&1 || { cat "$build/configure.log"; exit 1; }
  cmake --build "$build" -j "$(nproc)" > "$build/build.log" 2>&1 || { tail -50 "$build/build.log"; exit 1; }
  cmake --install "$build" > "$build/install.log" 2>&1 || { tail -50 "$build/install.log"; exit 1; }
  stamp msgs "$msgs_hash"
fi

# tf2_msgs/TFMessage (/tf, /tf_static): built like bruce_msgs, with bruce_msgs' fix for the wheels' include dirs
tf2_hash=$(hash_of "$ROOT"/tf2_msgs/CMakeLists.txt "$ROOT"/tf2_msgs/package.xml "$ROOT"/tf2_msgs/msg/*.msg \
  "$ROOT"/bruce_msgs/cmake/fix_wheel_include_dirs.cmake)
if ! fresh tf2_msgs "$tf2_hash"; then
  say "building tf2_msgs (TFMessage, ament_cmake + rosidl, about 20 s)"
  build="$VENV/build/tf2_msgs"
  rm -rf "$build"; mkdir -p "$build"
  export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV"
  cmake -S "$ROOT/tf2_msgs" -B "$build" -DCMAKE_INSTALL_PREFIX="$VENV" \
    -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF \
    -DCMAKE_PROJECT_INCLUDE="$ROOT/bruce_msgs/cmake/fix_wheel_include_dirs.cmake" \
    > "$build/configure.log" 2>&1 || { cat "$build/configure.log"; exit 1; }
  cmake --build "$build" -j "$(nproc)" > "$build/build.log" 2>&1 || { tail -50 "$build/build.log"; exit 1; }
  cmake --install "$build" > "$build/install.log" 2>&1 || { tail -50 "$build/install.log"; exit 1; }
  "$VENV/bin/python" -c "from tf2_msgs.msg import TFMessage" \
    || { echo "set-up failed: tf2_msgs was built but does not import" >&2; exit 1; }
  stamp tf2_msgs "$tf2_hash"
fi

pkg_hash=$(hash_of $(for p in "${PY_PACKAGES[@]}"; do echo "$ROOT/$p/setup.py" "$ROOT/$p/setup.cfg" "$ROOT/$p/package.xml"; done))
if ! fresh packages "$pkg_hash"; then
  say "installing the Python packages (editable): ${PY_PACKAGES[*]}"
  args=()
  for p in "${PY_PACKAGES[@]}"; do args+=(-e "$ROOT/$p"); done
  mkdir -p "$VENV/build"
  "$VENV/bin/python" -m pip install --quiet --no-deps --no-build-isolation "${args[@]}" \
    > "$VENV/build/pip-editable.log" 2>&1 || { cat "$VENV/build/pip-editable.log"; exit 1; }
  # a venv made before the `bruce` script moved from bruce_bringup to bruce_experiments: pip removed the old
  # bruce_bringup's script after installing the new one
  if [ ! -x "$VENV/bin/bruce" ]; then
    "$VENV/bin/python" -m pip install --quiet --no-deps --no-build-isolation -e "$ROOT/bruce_experiments" \
      >> "$VENV/build/pip-editable.log" 2>&1 || { cat "$VENV/build/pip-editable.log"; exit 1; }
  fi
  stamp packages "$pkg_hash"
fi

"$VENV/bin/python" -c "import rclpy, pinocchio, mujoco, osqp, bruce_msgs.msg, bruce_description" \
  || { echo "set-up check failed: the venv cannot import the stack" >&2; exit 1; }
say "compiling the numba kernels (about 30 s the first time, then cached)"
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST "$VENV/bin/python" "$ROOT/scripts/warm_up.py" \
  || { echo "set-up failed: the numba kernels do not compile" >&2; exit 1; }
say "ready: $VENV"
