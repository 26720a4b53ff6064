#!/usr/bin/env bash
# Install the Debian packages rrbot-lab uses when they are missing and we can:
# ROS 1 (ros_comm from Debian), offscreen GL for videos, Chromium for the
# report test. Never fatal: without root or apt, features degrade and say so.
set -u
PKGS=(python3-rospy python3-rosmaster python3-roslaunch python3-rostopic python3-rosbag
      ros-core python3-genpy python3-std-msgs python3-sensor-msgs python3-std-srvs
      ros-std-msgs ros-sensor-msgs ros-geometry-msgs python3-rosgraph-msgs ros-rosgraph-msgs
      libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 chromium)
# a Debian python3 needs python3-venv for `python3 -m venv`
"${PYTHON:-python3}" -c "import ensurepip" >/dev/null 2>&1 || PKGS+=(python3-venv)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if ! command -v apt-get >/dev/null 2>&1; then
  echo "install-system-deps: no apt-get; ROS tests will skip (missing: ${missing[*]})" >&2; exit 0
fi
SUDO=""
if [ "$(id -u)" != 0 ]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then SUDO="sudo -n"; else
    echo "install-system-deps: not root; ROS tests will skip (missing: ${missing[*]})" >&2; exit 0; fi
fi
echo "install-system-deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q >/dev/null 2>&1 || true
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null 2>&1 \
  || echo "install-system-deps: apt-get install failed; ROS/video/browser features may skip" >&2
exit 0
