#!/usr/bin/env bash
# Sets everything up, then runs the main job on its default: the paper's experiment offline
# (three loads, one_way and full: bags, figures, report) into results/paper, and the paper's
# cycle through the ROS graph (dynamics, control_profiles and the recorder as processes),
# recorded into results/ros_run/bag with figures made from that bag.
# Usage: bash scripts/main.sh [OUTPUT_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/results}
bash "$root/scripts/bootstrap.sh"
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
crane-sim paper --output "$out/paper"
rm -rf "$out/ros_run"
crane-sim run "$root/config/paper_cycle.yaml" --output "$out/ros_run"
crane-sim animate "$out/ros_run/bag" --output "$out/ros_run/animation.mp4" --fps 10
echo "main: done; see $out/paper/report.md and $out/ros_run/"
