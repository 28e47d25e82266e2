# Sourced by the project's scripts: the virtual environment, the ROS paths, DDS on loopback.
# CRANE_SIM_VENV overrides where the virtual environment lives.
_crane_sim_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
export CRANE_SIM_VENV=${CRANE_SIM_VENV:-$_crane_sim_root/.venv}
# shellcheck disable=SC1091
. "$CRANE_SIM_VENV/bin/activate"
if [ ! -f "$CRANE_SIM_VENV/.crane_sim_system_ros" ]; then
  # The ROS wheels put message definitions and the ament index under the venv.
  export AMENT_PREFIX_PATH="$CRANE_SIM_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-61}
export MPLBACKEND=${MPLBACKEND:-Agg}
export PYTHONWARNINGS=${PYTHONWARNINGS:-ignore::DeprecationWarning:lark.utils}
