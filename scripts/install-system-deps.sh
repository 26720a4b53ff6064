#!/usr/bin/env bash
# Install the Debian packages rrbot-lab uses when they are missing and we can:
# ROS 1 (ros_comm, rosout, robot_state_publisher and tf2 from Debian), what
# course scripts import besides rospy (numpy, matplotlib, scipy for the system
# python3), offscreen GL for videos and the camera, Chromium for the report test.
# Each group is installed on its own, so a package the archive
# lacks in one group does not block the others.
#
# Never fatal by default: without root/sudo or apt, features degrade and the
# ROS tests skip with a one-line reason. With RRBOT_REQUIRE_ROS=1 (CI) a ROS
# or course-Python package that is still missing afterwards is an error (exit 1).
set -u
ROS_PKGS=(python3-rospy python3-rosmaster python3-roslaunch python3-rostopic python3-rosservice
          python3-rosbag ros-core python3-genpy python3-genmsg python3-std-msgs
          python3-sensor-msgs python3-std-srvs python3-rosgraph-msgs ros-std-msgs
          ros-sensor-msgs ros-geometry-msgs ros-rosgraph-msgs
          rosout ros-robot-state-publisher python3-tf2-ros python3-tf2-msgs ros-tf2-msgs)
# what course scripts import besides rospy, from Debian so that `/usr/bin/python3 script.py`
# works as on the course's Ubuntu (required like ROS under RRBOT_REQUIRE_ROS=1)
COURSE_PKGS=(python3-numpy python3-matplotlib python3-scipy)
GL_PKGS=(libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6)
BROWSER_PKGS=(chromium)
# a Debian python3 needs python3-venv for `python3 -m venv` (pyenv/python.org builds do not)
PY_PKGS=()
"${PYTHON:-python3}" -c "import ensurepip" >/dev/null 2>&1 || PY_PKGS+=(python3-venv)
# a C compiler builds the passive robot's integration kernel (CI requires it)
command -v cc >/dev/null 2>&1 || PY_PKGS+=(gcc libc6-dev)

missing_of() {  # the packages of "$@" that are not installed
  local p
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"
  done
}

require_ros() { [ "${RRBOT_REQUIRE_ROS:-0}" = 1 ]; }

ros_missing=$(missing_of "${ROS_PKGS[@]}" "${COURSE_PKGS[@]}")
other_missing=$(missing_of "${GL_PKGS[@]}" "${BROWSER_PKGS[@]}" "${PY_PKGS[@]}")
[ -z "$ros_missing$other_missing" ] && exit 0

fail_or_warn() {  # $1: why nothing could be installed
  echo "install-system-deps: $1; ROS tests will skip (missing: $(echo $ros_missing $other_missing))" >&2
  if require_ros && [ -n "$ros_missing" ]; then
    echo "install-system-deps: RRBOT_REQUIRE_ROS=1 and ROS 1 packages are missing:" \
         $ros_missing >&2
    exit 1
  fi
  exit 0
}

command -v apt-get >/dev/null 2>&1 || fail_or_warn "no apt-get"
SUDO=""
if [ "$(id -u)" != 0 ]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then SUDO="sudo -n"; else
    fail_or_warn "not root (and no passwordless sudo)"; fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q >/dev/null 2>&1 || echo "install-system-deps: apt-get update failed" >&2

install_group() {  # $1: group name, rest: packages
  local name=$1; shift
  [ $# -eq 0 ] && return 0
  echo "install-system-deps: installing $name: $*" >&2
  $SUDO apt-get install -y -q --no-install-recommends "$@" >/dev/null 2>&1 \
    || echo "install-system-deps: could not install $name ($*); related features may skip" >&2
}
# shellcheck disable=SC2086  # word splitting of the package lists is intended
install_group "Python venv" $(missing_of "${PY_PKGS[@]}")
# shellcheck disable=SC2086
install_group "ROS 1" $(missing_of "${ROS_PKGS[@]}")
# shellcheck disable=SC2086
install_group "course Python (numpy, matplotlib, scipy)" $(missing_of "${COURSE_PKGS[@]}")
# shellcheck disable=SC2086
install_group "offscreen GL" $(missing_of "${GL_PKGS[@]}")
# shellcheck disable=SC2086
install_group "Chromium" $(missing_of "${BROWSER_PKGS[@]}")

still=$(missing_of "${ROS_PKGS[@]}" "${COURSE_PKGS[@]}")
if [ -n "$still" ]; then
  echo "install-system-deps: ROS 1 / course Python packages still missing: $(echo $still)" >&2
  require_ros && exit 1
fi
exit 0
