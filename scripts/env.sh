# Source this file (or let the Makefile do it) to use the stack from a shell.
# DDS stays on this machine unless you opt out explicitly, e.g. on a robot
# network: BRUCE_NETWORK_DISCOVERY=1 (then ROS_AUTOMATIC_DISCOVERY_RANGE is left alone).
_BRUCE_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="${BRUCE_VENV:-$_BRUCE_ROOT/.venv}"
export PATH="$VIRTUAL_ENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
if [ -z "${BRUCE_NETWORK_DISCOVERY:-}" ]; then
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
fi
# Headless MuJoCo rendering (EGL) unless a display exists; MuJoCo picks it at import time.
if [ -z "${DISPLAY:-}" ]; then export MUJOCO_GL="${MUJOCO_GL:-egl}"; fi
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
