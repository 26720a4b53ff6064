"""The venv sees Debian's ROS 1 Python packages without Debian's copies hiding its own.

Source of the failure this guards against: Python's import system prefers a regular
package (a folder with ``__init__.py``) anywhere on ``sys.path`` over a namespace
package earlier on it (PEP 420, "Specification"). Debian's python3-matplotlib ships
``mpl_toolkits/__init__.py``; the venv's matplotlib has ``mpl_toolkits`` as a namespace
package. Naming the whole of ``/usr/lib/python3/dist-packages`` in a ``.pth`` made
Debian's win, and every figure printed "Unable to import Axes3D".
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import pytest

SYS_DIST = Path("/usr/lib/python3/dist-packages")


def test_the_venv_keeps_its_own_namespace_packages():
    import mpl_toolkits

    venv = Path(sys.prefix).resolve()
    for part in mpl_toolkits.__path__:
        assert Path(part).resolve().is_relative_to(venv), part
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib warns when mplot3d does not load
        fig = plt.figure()
        ax = fig.add_subplot(projection="3d")
        assert ax.name == "3d"
        plt.close(fig)


@pytest.mark.skipif(not SYS_DIST.is_dir(), reason="not Debian: no system dist-packages")
def test_system_modules_the_venv_lacks_are_linked_and_the_rest_are_not():
    site = Path(next(p for p in sys.path if p.endswith("site-packages")))
    pth = site / "zz-system-ros.pth"
    if not pth.exists():
        pytest.skip("scripts/link-system-ros.sh has not run on this venv")
    farm = Path(pth.read_text().strip())
    linked = {e.name for e in farm.iterdir()}
    # the venv's own numpy and matplotlib must never be shadowed or doubled
    assert not {"numpy", "matplotlib", "mpl_toolkits", "scipy"} & linked
    if (SYS_DIST / "rospy").is_dir():
        assert "rospy" in linked
        out = subprocess.run([sys.executable, "-c", "import rospy; print(rospy.__file__)"],
                             capture_output=True, text=True, check=True).stdout
        assert out.startswith(str(farm))
