#!/usr/bin/env bash
# Let the venv see Debian's ROS 1 Python packages (rospy, genpy, std_msgs, ...)
# through a .pth file, placed last on sys.path, naming VENV/system-ros: links to the
# modules of /usr/lib/python3/dist-packages the venv lacks (its own numpy, matplotlib
# etc. win). Usage: link-system-ros.sh [VENV]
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
# Not the whole folder: a regular package there beats a namespace package of the venv's
# wherever it sits on sys.path (Debian's mpl_toolkits/__init__.py hid the venv's
# matplotlib's mpl_toolkits: "Unable to import Axes3D"). So the venv sees a folder of
# links to the system's top-level modules that the venv does not have itself, rebuilt
# on every ./run.sh so Debian packages installed later appear.
"$VENV/bin/python" - "$SYS_DIST" "$SITE" "$VENV/system-ros" <<'PY'
import re, shutil, sys
from pathlib import Path

sys_dist, site, farm = (Path(a) for a in sys.argv[1:4])


def top_name(entry: Path) -> str | None:
    """The import (or distribution) name an entry of a site folder provides."""
    name = entry.name
    if name in ("__pycache__",) or name.endswith(".pth"):
        return None
    if name.endswith((".dist-info", ".egg-info")):
        return "dist:" + re.split(r"[-.]", name)[0].lower().replace("_", "-")
    if name.endswith(".egg-link"):
        return None
    return re.sub(r"(\.cpython-[^.]*|\.abi3)?\.(py|so)$", "", name)


own = {top_name(e) for e in site.iterdir()} - {None}
tmp = farm.with_name(farm.name + ".tmp")
shutil.rmtree(tmp, ignore_errors=True)
tmp.mkdir()
for entry in sys_dist.iterdir():
    key = top_name(entry)
    if key is not None and key not in own:
        (tmp / entry.name).symlink_to(entry)
shutil.rmtree(farm, ignore_errors=True)
tmp.rename(farm)
PY
echo "$(cd "$VENV/system-ros" && pwd)" > "$SITE/zz-system-ros.pth"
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
