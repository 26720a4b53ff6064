"""The world the RRBot's camera and laser see: the URDF, rrbot.world's ground and sun, in MuJoCo.

The physics robot (:mod:`rrbot_lab.sim.physics`) has no ground and no
camera; the sensors get their own compiled model of the same URDF (and the
same ``--set`` variation), to which :func:`scene_spec` adds

* what ``rrbot.world`` includes: ``model://ground_plane`` (a plane at z = 0,
  100 m × 100 m, colour Gazebo/Grey) and ``model://sun`` (a directional light,
  direction (−0.5, 0.1, −0.9), diffuse 0.8), with Gazebo's default grey
  background (scene ``<background>`` 0.7 0.7 0.7) as a flat sky;
* the camera, on the URDF body the sensor references (``camera_link``, whose
  pose MuJoCo reads from the URDF's ``camera_joint`` origin) at the sensor's
  ``<pose>``; a Gazebo camera looks along its frame's +x with +z up, a MuJoCo
  camera along its −z with +y up, hence the fixed rotation :data:`GAZEBO_TO_MUJOCO_CAMERA`;
* a site at the laser's frame (``hokuyo_link`` + the sensor's ``<pose>``).

The links' geoms are the URDF's collision boxes (MuJoCo keeps one geom per
link; here visual and collision geometry are the same boxes). The laser's own
housing is moved to geom group :data:`SELF_GROUP`, which the ray casts skip:
Gazebo's rays start at ``range_min`` (0.1 m), beyond the 0.05 m half-size box.
Each sensor update copies the robot's joint positions in and runs
``mj_kinematics`` (no dynamics).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import ParamsError
from .sensor_specs import CameraSpec, LaserSpec

__all__ = [
    "CAMERA_NAME",
    "GAZEBO_TO_MUJOCO_CAMERA",
    "GROUND_HALF_SIZE",
    "LASER_SITE",
    "SELF_GROUP",
    "SensorScene",
    "rpy_matrix",
    "scene_spec",
]

#: camera and site names added to the model
CAMERA_NAME = "rrbot_sensor_camera"
LASER_SITE = "rrbot_sensor_laser"
#: geom group of the laser's own housing (not seen by its rays)
SELF_GROUP = 4
#: model://ground_plane: <plane><normal>0 0 1</normal><size>100 100</size>, half size m
GROUND_HALF_SIZE = 50.0
#: Gazebo/Grey (gazebo media/materials/scripts/gazebo.material: diffuse 0.7)
GROUND_RGBA = (0.7, 0.7, 0.7, 1.0)
#: Gazebo's default scene background colour (sdf <scene><background>)
SKY_RGB = (0.7, 0.7, 0.7)
#: model://sun: <direction>-0.5 0.1 -0.9</direction>, <diffuse>0.8 0.8 0.8 1</diffuse>
SUN_DIRECTION = (-0.5, 0.1, -0.9)
SUN_DIFFUSE = (0.8, 0.8, 0.8)
#: Gazebo camera frame (x forward, y left, z up) → MuJoCo camera axes (x right, y up, −z
#: forward): the columns are MuJoCo's camera x, y, z in the Gazebo frame
GAZEBO_TO_MUJOCO_CAMERA = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation of URDF/SDF roll-pitch-yaw (fixed axes x, y, z): Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _quat(R: np.ndarray) -> list[float]:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q.tolist()


def _link_body(spec, link: str, what: str, urdf: Path):
    body = spec.body(link)
    if body is None:
        raise ParamsError(f"URDF {urdf} has no link {link!r} for the {what} that rrbot.gazebo "
                          f"attaches to it")
    return body


def scene_spec(urdf: str | Path | None = None, *, params=None, camera: CameraSpec | None = None,
               laser: LaserSpec | None = None):
    """The sensors' MjSpec: the URDF (with ``params``), ground, sun, sky, camera and laser site.

    Parameters
    ----------
    urdf : path, optional
        Robot description (default the project's).
    params : RobotParams, optional
        The physics robot's variation (``rrbot ros --set``), so links are where it has them.
    camera, laser : CameraSpec, LaserSpec, optional
        Sensors to add (None: left out).

    Raises
    ------
    ParamsError
        One line if the URDF lacks a sensor's link.
    """
    import mujoco

    from ..params import urdf_path
    from ..report.video import _urdf_colours
    from ..sim.physics import load_mujoco_spec

    path = Path(urdf) if urdf is not None else urdf_path()
    spec = load_mujoco_spec(path, params=params)
    for link, rgba in _urdf_colours(path).items():
        body = spec.body(link)
        if body is not None:
            for g in body.geoms:
                g.rgba = rgba
    world = spec.worldbody
    world.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[GROUND_HALF_SIZE, GROUND_HALF_SIZE, 1],
                   rgba=list(GROUND_RGBA), contype=0, conaffinity=0)
    world.add_light(type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0, 0, 10],
                    dir=list(SUN_DIRECTION), diffuse=list(SUN_DIFFUSE),
                    specular=[0.2, 0.2, 0.2], castshadow=False)
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.headlight.diffuse = [0.2, 0.2, 0.2]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    if camera is not None:
        body = _link_body(spec, camera.link, f"camera {camera.name}", path)
        R = rpy_matrix(*camera.pose[3:]) @ GAZEBO_TO_MUJOCO_CAMERA
        body.add_camera(name=CAMERA_NAME, pos=list(camera.pose[:3]), quat=_quat(R),
                        fovy=math.degrees(camera.fovy))
        spec.add_texture(name="rrbot_sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                         builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT, rgb1=list(SKY_RGB),
                         rgb2=list(SKY_RGB), width=8, height=8)
        spec.visual.global_.offwidth = max(camera.width, 1)
        spec.visual.global_.offheight = max(camera.height, 1)
        spec.visual.quality.shadowsize = 0  # castshadow is off everywhere
        spec.visual.quality.offsamples = 0  # no multisampling (Gazebo's camera has none)
    if laser is not None:
        body = _link_body(spec, laser.link, f"laser {laser.name}", path)
        body.add_site(name=LASER_SITE, pos=list(laser.pose[:3]),
                      quat=_quat(rpy_matrix(*laser.pose[3:])))
        for g in body.geoms:
            g.group = SELF_GROUP
    return spec


class SensorScene:
    """The compiled sensor model and its data; :meth:`pose` moves the arm there.

    Parameters are those of :func:`scene_spec`.
    """

    def __init__(self, urdf: str | Path | None = None, *, params=None,
                 camera: CameraSpec | None = None, laser: LaserSpec | None = None,
                 xml: str | None = None) -> None:
        import mujoco

        from ..sim.physics import JOINT_NAMES

        if xml is not None:
            self.model = mujoco.MjSpec.from_string(xml).compile()
        else:
            self.spec = scene_spec(urdf, params=params, camera=camera, laser=laser)
            self.model = self.spec.compile()
        m = self.model
        if camera is not None:
            # Gazebo's clip planes (MuJoCo keeps them as fractions of the model's extent)
            m.vis.map.znear = camera.near / m.stat.extent
            m.vis.map.zfar = camera.far / m.stat.extent
        self.data = mujoco.MjData(m)
        self._qadr = [int(m.joint(nm).qposadr[0]) for nm in JOINT_NAMES]
        self._mujoco = mujoco

    def to_xml(self) -> str:
        """The scene as MJCF (for the camera process)."""
        return self.spec.to_xml()

    def pose(self, q: Sequence[float]) -> None:
        """Put the joints at ``q`` (rad, joint1, joint2) and update the kinematics."""
        d = self.data
        for a, v in zip(self._qadr, q, strict=True):
            d.qpos[a] = float(v)
        self._mujoco.mj_kinematics(self.model, d)
        self._mujoco.mj_camlight(self.model, d)
