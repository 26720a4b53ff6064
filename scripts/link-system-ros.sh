#!/usr/bin/env bash
# Let the venv see Debian's ROS 1 Python packages (rospy, genpy, std_msgs, ...)
# through a .pth file naming /usr/lib/python3/dist-packages, placed last on
# sys.path so the venv's own numpy etc. win. Usage: link-system-ros.sh [VENV]
#
# Debian's ROS packages are built for the system python3 (3.11 on bookworm);
# a venv of another minor version would import them but their compiled parts
# (roslz4 for compressed bags, yaml's C loader) would not load: warn then.
# With RRBOT_REQUIRE_ROS=1 (CI), a venv that still cannot import rospy is an
# error (exit 1).
set -eu
VENV=${1:-.venv}
SYS_DIST=/usr/lib/python3/dist-packages
SITE=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
if [ ! -d "$SYS_DIST" ]; then
  echo "link-system-ros: $SYS_DIST does not exist (not Debian?); ROS tests will skip" >&2
  [ "${RRBOT_REQUIRE_ROS:-0}" = 1 ] && exit 1
  exit 0
fi
echo "$SYS_DIST" > "$SITE/zz-system-ros.pth"
venv_ver=$("$VENV/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
if [ -x /usr/bin/python3 ]; then
  sys_ver=$(/usr/bin/python3 -c 'import sys; print("%d.%d" % sys.version_info[:2])')
  if [ "$venv_ver" != "$sys_ver" ]; then
    echo "link-system-ros: the venv runs Python $venv_ver but Debian's ROS is built for" \
         "$sys_ver; recreate the venv with /usr/bin/python3 if ROS imports fail" >&2
  fi
fi
# course scripts run with the system python and import numpy/scipy/matplotlib and tf2_ros
# (Debian's, from install-system-deps.sh); the venv keeps its own numpy (the .pth is last)
if [ -x /usr/bin/python3 ] && ! /usr/bin/python3 -c 'import numpy, scipy, matplotlib, tf2_ros' \
    >/dev/null 2>&1; then
  echo "link-system-ros: /usr/bin/python3 cannot import numpy, scipy, matplotlib and tf2_ros" \
       "(install them with scripts/install-system-deps.sh as root)" >&2
  [ "${RRBOT_REQUIRE_ROS:-0}" = 1 ] && exit 1
fi
if ! "$VENV/bin/python" -c 'import rospy, genpy, std_msgs.msg' >/dev/null 2>&1; then
  echo "link-system-ros: the venv cannot import rospy yet (install ROS 1 with" \
       "scripts/install-system-deps.sh as root); ROS tests will skip" >&2
  [ "${RRBOT_REQUIRE_ROS:-0}" = 1 ] && exit 1
fi
exit 0
