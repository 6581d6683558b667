# Source me: `source scripts/env.sh` gives this shell the project's ROS 2 environment
# (the virtualenv with ROS 2 Jazzy wheels + the built workspace), so `ros2 run tol_sim sim_node`
# works. Run ./scripts/setup first (./scripts/test and ./scripts/run do it for you).
# With a stock ROS 2 install, source /opt/ros/jazzy/setup.bash and ros_ws/install/setup.bash
# instead.
_tol_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
if [ ! -x "$_tol_root/.venv/bin/python" ] || [ ! -f "$_tol_root/ros_ws/install/local_setup.bash" ]; then
  echo "scripts/env.sh: not set up yet, run $_tol_root/scripts/setup first" >&2
  return 1 2>/dev/null || exit 1
fi
export VIRTUAL_ENV="$_tol_root/.venv"
case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;; esac
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$VIRTUAL_ENV:"*) ;;
  *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
# shellcheck disable=SC1091
. "$_tol_root/ros_ws/install/local_setup.bash"
# ros2cli is not on PyPI: fall back to the project's minimal front end (ros2 run / topic list).
if ! command -v ros2 >/dev/null 2>&1 || [ "$(command -v ros2)" = "$_tol_root/scripts/bin/ros2" ]; then
  case ":$PATH:" in *":$_tol_root/scripts/bin:"*) ;; *) export PATH="$PATH:$_tol_root/scripts/bin" ;; esac
fi
# Keep DDS traffic on this host unless the user chose otherwise (several machines: set
# ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET and a common ROS_DOMAIN_ID).
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_LOG_DIR="${ROS_LOG_DIR:-$_tol_root/ros_ws/log/ros}"
export TOL_ROOT="$_tol_root"
unset _tol_root
