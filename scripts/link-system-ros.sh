#!/usr/bin/env bash
# Let the venv see Debian's ROS 1 Python packages (rospy, genpy, std_msgs, ...)
# through a .pth file naming /usr/lib/python3/dist-packages, placed last on
# sys.path so the venv's own numpy etc. win.
set -eu
VENV=${1:-.venv}
SITE=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
echo "/usr/lib/python3/dist-packages" > "$SITE/zz-system-ros.pth"
