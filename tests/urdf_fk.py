"""The RRBot's kinematics and statics from its URDF, with numpy only (never MuJoCo).

Import from test modules: ``from urdf_fk import fk, com, gravity_torques``. Link
frames chain the URDF's joint origins and rotations about the joints' +y axes;
centres of mass lump fixed children (the 1e-5 kg camera and laser on link3) as
Gazebo's URDF→SDF conversion and MuJoCo both do.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

Y = np.array([0.0, 1.0, 0.0])
GRAVITY = np.array([0.0, 0.0, -9.81])  # m/s², the URDF world (Gazebo's default)


def _urdf():
    from rrbot_lab.params import urdf_path

    return ET.parse(urdf_path()).getroot()


def _origin(joint) -> np.ndarray:
    return np.array([float(v) for v in joint.find("origin").get("xyz").split()])


def ry(a: float) -> np.ndarray:
    """Rotation by ``a`` rad about +y."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def fk(q1: float, q2: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{link: (frame origin m, rotation)} in the world for joint angles (q1, q2) rad."""
    root = _urdf()
    j = {e.get("name"): e for e in root.findall("joint")}
    for name in ("joint1", "joint2"):
        assert j[name].find("axis").get("xyz").split() == ["0", "1", "0"]
    p2, r2 = _origin(j["joint1"]), ry(q1)
    p3, r3 = p2 + r2 @ _origin(j["joint2"]), r2 @ ry(q2)
    return {"link1": (np.zeros(3), np.eye(3)), "link2": (p2, r2), "link3": (p3, r3)}


def com(link: str) -> tuple[float, np.ndarray]:
    """Mass (kg) and centre of mass (m, in the link's frame) of ``link`` with its lumped
    fixed children."""
    root = _urdf()
    links = {e.get("name"): e for e in root.findall("link")}

    def inertial(name):
        e = links[name].find("inertial")
        return float(e.find("mass").get("value")), np.array(
            [float(v) for v in e.find("origin").get("xyz").split()])

    m, c = inertial(link)
    total, moment = m, m * c
    for j in root.findall("joint"):
        if j.get("type") == "fixed" and j.find("parent").get("link") == link:
            child = j.find("child").get("link")
            if links[child].find("inertial") is not None:
                mc, cc = inertial(child)
                total += mc
                moment = moment + mc * (_origin(j) + cc)
    return total, moment / total


def gravity_torques(q1: float, q2: float) -> np.ndarray:
    """Torques gravity exerts on (joint1, joint2), N·m (holding the arm takes minus these)."""
    f = fk(q1, q2)
    (m2, c2), (m3, c3) = com("link2"), com("link3")
    c2 = f["link2"][0] + f["link2"][1] @ c2
    c3 = f["link3"][0] + f["link3"][1] @ c3
    p1, p2 = f["link2"][0], f["link3"][0]  # on the joints' axes
    return np.array([Y @ (np.cross(c2 - p1, m2 * GRAVITY) + np.cross(c3 - p1, m3 * GRAVITY)),
                     Y @ np.cross(c3 - p2, m3 * GRAVITY)])
