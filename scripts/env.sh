# Source this file (or let the Makefile do it) to use the stack from a shell.
# DDS stays on this machine unless you opt in explicitly, e.g. on a robot network:
# BRUCE_NETWORK_DISCOVERY=1 (or true, yes, on; any case), then ROS_AUTOMATIC_DISCOVERY_RANGE
# is left alone. Any other value (0, false, no, ...) keeps LOCALHOST; a range you set yourself
# to something else is kept, with a warning (the same rule as bruce_description/rosenv.py).
_BRUCE_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="${BRUCE_VENV:-$_BRUCE_ROOT/.venv}"
export PATH="$VIRTUAL_ENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
_bruce_opt_in="$(printf '%s' "${BRUCE_NETWORK_DISCOVERY:-}" | tr '[:upper:]' '[:lower:]')"
_bruce_range="$(printf '%s' "${ROS_AUTOMATIC_DISCOVERY_RANGE:-}" | tr '[:lower:]' '[:upper:]')"
case "$_bruce_opt_in" in
  1|true|yes|on) ;;
  *)
    case "$_bruce_opt_in" in
      ""|0|false|no|off) ;;
      *) echo "bruce: warning: BRUCE_NETWORK_DISCOVERY='$BRUCE_NETWORK_DISCOVERY' is not a true value" \
           "(1, true, yes, on): discovery stays on this machine" >&2 ;;
    esac
    case "$_bruce_range" in
      ""|LOCALHOST) export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ;;
      *) echo "bruce: warning: ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE set in the environment" \
           "is respected although BRUCE_NETWORK_DISCOVERY is not set to a true value:" \
           "DDS discovery may leave this machine" >&2 ;;
    esac ;;
esac
unset _bruce_opt_in _bruce_range
# Headless MuJoCo rendering (EGL) unless a display exists; MuJoCo picks it at import time.
if [ -z "${DISPLAY:-}" ]; then export MUJOCO_GL="${MUJOCO_GL:-egl}"; fi
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
