#!/usr/bin/env bash
# Build the package with colcon (no ROS install needed) into a scratch workspace, check that the
# install holds what `ros2 run delan_ros <node>` and `ros2 launch delan_ros estimator.launch.py`
# look up (ament index entry, the three executables, launch file, params), and that the installed
# `estimator` executable starts with the installed bundled model and shuts down cleanly on SIGINT.
set -euo pipefail
set -m  # job control: the background estimator gets SIGINT (a non-interactive shell would ignore it)
cd "$(dirname "$0")/.."
repo=$(pwd)
ws=$(mktemp -d /tmp/delan_colcon.XXXXXX)
mkdir -p "$ws/src"
mkdir -p "$ws/src/delan_ros"
git ls-files -z | tar --null -T - -cf - | tar -xf - -C "$ws/src/delan_ros"
cd "$ws"
"${COLCON:-$repo/.venv/bin/colcon}" build --base-paths src 2>&1 | tail -n 5
inst="$ws/install/delan_ros"
# what `ros2 run` / `ros2 launch` look up: the ament index entry and lib/<package>/<executable>
for f in share/ament_index/resource_index/packages/delan_ros share/delan_ros/package.xml \
         share/delan_ros/launch/estimator.launch.py share/delan_ros/params/estimator.yaml; do
  [ -f "$inst/$f" ] || { echo "colcon: $inst/$f is missing" >&2; exit 1; }
done
for node in estimator recorder rtde_bridge; do
  [ -x "$inst/lib/delan_ros/$node" ] || { echo "colcon: $inst/lib/delan_ros/$node is missing" >&2; exit 1; }
done
exe="$inst/lib/delan_ros/estimator"
log="$ws/estimator.log"
PYTHONPATH="$ws/install/delan_ros/lib/python3.11/site-packages:${PYTHONPATH:-}" \
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST "$exe" --ros-args \
  -p model:="$ws/install/delan_ros/share/delan_ros/trained_models/ur10e_delan_motor.pt" >"$log" 2>&1 &
pid=$!
# a loaded machine needs a while to import torch and build the model (up to 120 s here)
for _ in $(seq 1 1200); do grep -q "started" "$log" && break; kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
kill -INT "$pid" 2>/dev/null || true
for _ in $(seq 1 300); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
if kill -0 "$pid" 2>/dev/null; then
  kill -KILL "$pid"; cat "$log"; echo "colcon: estimator did not stop within 30 s of SIGINT" >&2; exit 1
fi
rc=0; wait "$pid" || rc=$?
cat "$log"
grep -q "started" "$log" || { echo "colcon: estimator did not start" >&2; exit 1; }
grep -q "ur10e_delan_motor.pt (ur10e)" "$log" || { echo "colcon: estimator did not load the installed model" >&2; exit 1; }
[ "$rc" -eq 0 ] || { echo "colcon: estimator exited with $rc after SIGINT" >&2; exit 1; }
echo "colcon build OK: $exe starts and stops on SIGINT"
rm -rf "$ws"
