"""The RRBot's camera and laser as ``rrbot.gazebo`` declares them (parsed, never retyped).

``assets/rrbot.gazebo`` is a verbatim copy of gazebo_ros_demos'
``rrbot_description/urdf/rrbot.gazebo`` (also in ``docs/reference/rrbot/``).
:func:`camera_spec` and :func:`laser_spec` read its ``<sensor>`` elements and
their gazebo_ros plugins into frozen dataclasses; every number a sensor uses
comes from there. What the plugins make of them:

* topics: gazebo_ros_camera advertises ``<cameraName>/<imageTopicName>`` and
  ``<cameraName>/<cameraInfoTopicName>`` relative to the root namespace
  (no ``robotNamespace``), i.e. ``/rrbot/camera1/image_raw``;
  gazebo_ros_gpu_laser advertises ``<topicName>`` (``/rrbot/laser/scan``);
* ``frame_id``: ``<frameName>`` resolved with an empty tf_prefix (tf::resolve
  drops a leading ``/``): ``camera_link_optical``, ``hokuyo_link``;
* camera intrinsics (gazebo_ros_camera_utils.cpp, ``Init``): focal length
  f = width / (2 tan(hfov / 2)) when ``<focalLength>`` is 0, and
  ``Cx``/``Cy`` of 0 become (width + 1) / 2 and (height + 1) / 2; K = [f 0 cx;
  0 f cy; 0 0 1], R = I, P = [f 0 cx −f·hackBaseline; 0 f cy 0; 0 0 1 0],
  D = [k1 k2 t1 t2 k3], model ``plumb_bob``;
* laser angles (GpuRaySensor.cc): ``samples × resolution`` ranges from
  ``min_angle`` to ``max_angle`` inclusive, step (max − min) / (count − 1).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ..errors import ParamsError

__all__ = [
    "CameraSpec",
    "LaserSpec",
    "camera_spec",
    "gazebo_path",
    "laser_spec",
]


def gazebo_path() -> Path:
    """Path of the shipped ``rrbot.gazebo`` (the sensors' single source)."""
    return Path(str(resources.files("rrbot_lab") / "assets" / "rrbot.gazebo"))


@dataclass(frozen=True, kw_only=True)
class CameraSpec:
    """A ``<sensor type="camera">`` with its ``libgazebo_ros_camera.so`` plugin."""

    name: str  # sensor name (camera1)
    link: str  # URDF link the sensor is attached to
    pose: tuple[float, float, float, float, float, float]  # in the link: m (xyz), rad (rpy)
    update_rate: float  # Hz of sim time
    hfov: float  # horizontal field of view, rad
    width: int  # px
    height: int  # px
    image_format: str  # Gazebo pixel format (R8G8B8)
    near: float  # clip plane, m
    far: float  # clip plane, m
    noise_mean: float  # Gaussian noise added per pixel to every channel, colour in [0, 1]
    noise_std: float  # same units
    image_topic: str  # resolved ROS topic
    info_topic: str  # resolved ROS topic
    frame_id: str  # header.frame_id
    hack_baseline: float  # m (P[3] = −f·baseline)
    distortion: tuple[float, float, float, float, float]  # D = k1, k2, t1, t2, k3
    focal_length: float  # px, 0 = from hfov
    cx: float  # px, 0 = (width + 1) / 2
    cy: float  # px, 0 = (height + 1) / 2

    @property
    def encoding(self) -> str:
        """sensor_msgs/Image encoding of the format (gazebo_ros_camera_utils: R8G8B8 → rgb8)."""
        encodings = {"R8G8B8": "rgb8", "B8G8R8": "bgr8", "L8": "mono8", "L16": "mono16"}
        if self.image_format not in encodings:
            raise ParamsError(f"camera {self.name}: image format {self.image_format!r} is not "
                              f"supported; use one of {', '.join(encodings)}")
        return encodings[self.image_format]

    @property
    def f(self) -> float:
        """Focal length, px: ``<focalLength>`` or width / (2 tan(hfov / 2))."""
        return self.focal_length or self.width / (2.0 * math.tan(self.hfov / 2.0))

    @property
    def fovy(self) -> float:
        """Vertical field of view, rad, for square pixels (Gazebo's camera)."""
        return 2.0 * math.atan(math.tan(self.hfov / 2.0) * self.height / self.width)

    def intrinsics(self) -> dict[str, list[float]]:
        """K, R, P, D of CameraInfo as gazebo_ros_camera_utils.cpp fills them (row-major)."""
        f = self.f
        tx = 0.0 - f * self.hack_baseline  # 0.0 - 0.0 is +0.0
        cx = self.cx or (self.width + 1.0) / 2.0
        cy = self.cy or (self.height + 1.0) / 2.0
        return {"K": [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
                "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                "P": [f, 0.0, cx, tx, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
                "D": list(self.distortion)}


@dataclass(frozen=True, kw_only=True)
class LaserSpec:
    """A ``<sensor type="ray|gpu_ray">`` with its gazebo_ros laser plugin."""

    name: str  # sensor name
    sensor_type: str  # ray or gpu_ray
    link: str  # URDF link the sensor is attached to
    pose: tuple[float, float, float, float, float, float]  # in the link: m, rad
    update_rate: float  # Hz of sim time
    samples: int  # horizontal rays
    resolution: float  # ranges per ray (samples × resolution ranges)
    min_angle: float  # rad, about the sensor's z from its x axis
    max_angle: float  # rad
    range_min: float  # m
    range_max: float  # m
    range_resolution: float  # m (declared; Gazebo does not quantize with it)
    noise_mean: float  # m
    noise_std: float  # m
    topic: str  # resolved ROS topic
    frame_id: str  # header.frame_id

    @property
    def count(self) -> int:
        """Number of ranges: samples × resolution (at least 1), as GpuRaySensor::RangeCount."""
        return max(1, int(self.samples * self.resolution))

    @property
    def angle_increment(self) -> float:
        """rad between ranges: (max − min) / (count − 1) (GpuRaySensor::AngleResolution)."""
        return (self.max_angle - self.min_angle) / (self.count - 1) if self.count > 1 else 0.0

    def angles(self) -> list[float]:
        """The ray angles, rad, min to max inclusive."""
        return [self.min_angle + i * self.angle_increment for i in range(self.count)]


# ----- parsing ------------------------------------------------------------------------------
def _root(path: Path | None) -> tuple[Path, ET.Element]:
    path = Path(path) if path is not None else gazebo_path()
    try:
        return path, ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ParamsError(f"gazebo file {path} could not be read: {exc}") from None


def _sensor(root: ET.Element, types: tuple[str, ...], path: Path) -> tuple[str, ET.Element]:
    for gz in root.findall("gazebo"):
        for s in gz.findall("sensor"):
            if s.get("type") in types:
                return gz.get("reference", ""), s
    raise ParamsError(f"{path}: no <sensor type={'|'.join(types)}> declared")


def _text(el: ET.Element, tag: str, path: Path, default: str | None = None) -> str:
    node = el.find(tag)
    if node is None or node.text is None:
        if default is not None:
            return default
        raise ParamsError(f"{path}: <{el.tag} name={el.get('name')!r}> lacks <{tag}>")
    return node.text.strip()


def _num(el: ET.Element, tag: str, path: Path, default: float | None = None) -> float:
    text = _text(el, tag, path, None if default is None else repr(default))
    try:
        return float(text)
    except ValueError:
        raise ParamsError(f"{path}: <{tag}> is {text!r}, not a number") from None


def _pose(el: ET.Element, path: Path) -> tuple[float, float, float, float, float, float]:
    text = _text(el, "pose", path, "0 0 0 0 0 0")
    try:
        vals = tuple(float(v) for v in text.split())
    except ValueError:
        vals = ()
    if len(vals) != 6:
        raise ParamsError(f"{path}: sensor <pose> {text!r} must be six numbers (x y z r p y)")
    return vals  # type: ignore[return-value]


def _plugin(sensor: ET.Element, filenames: tuple[str, ...], path: Path) -> ET.Element:
    for p in sensor.findall("plugin"):
        if p.get("filename") in filenames:
            return p
    raise ParamsError(f"{path}: sensor {sensor.get('name')!r} has no {' or '.join(filenames)} "
                      "plugin")


def _frame(plugin: ET.Element, path: Path) -> str:
    # tf::resolve with an empty tf_prefix strips a leading '/'
    return _text(plugin, "frameName", path, "/world").lstrip("/")


def _topic(*parts: str) -> str:
    return "/" + "/".join(p.strip("/") for p in parts if p.strip("/"))


def camera_spec(path: str | Path | None = None) -> CameraSpec:
    """The camera of ``rrbot.gazebo`` (or ``path``) with its gazebo_ros_camera plugin.

    Raises
    ------
    ParamsError
        One line if the file is unreadable or the camera is incomplete.
    """
    path, root = _root(path)
    link, s = _sensor(root, ("camera",), path)
    cam = s.find("camera")
    if cam is None:
        raise ParamsError(f"{path}: camera sensor {s.get('name')!r} lacks <camera>")
    img = cam.find("image")
    clip = cam.find("clip")
    noise = cam.find("noise")
    if img is None or clip is None:
        raise ParamsError(f"{path}: camera {s.get('name')!r} lacks <image> or <clip>")
    plug = _plugin(s, ("libgazebo_ros_camera.so",), path)
    name = _text(plug, "cameraName", path, "")
    return CameraSpec(
        name=s.get("name", "camera"), link=link, pose=_pose(s, path),
        update_rate=_num(s, "update_rate", path, 0.0), hfov=_num(cam, "horizontal_fov", path),
        width=int(_num(img, "width", path)), height=int(_num(img, "height", path)),
        image_format=_text(img, "format", path, "R8G8B8"),
        near=_num(clip, "near", path), far=_num(clip, "far", path),
        noise_mean=_num(noise, "mean", path, 0.0) if noise is not None else 0.0,
        noise_std=_num(noise, "stddev", path, 0.0) if noise is not None else 0.0,
        image_topic=_topic(name, _text(plug, "imageTopicName", path, "image_raw")),
        info_topic=_topic(name, _text(plug, "cameraInfoTopicName", path, "camera_info")),
        frame_id=_frame(plug, path), hack_baseline=_num(plug, "hackBaseline", path, 0.0),
        distortion=tuple(_num(plug, t, path, 0.0) for t in (  # type: ignore[arg-type]
            "distortionK1", "distortionK2", "distortionT1", "distortionT2", "distortionK3")),
        focal_length=_num(plug, "focalLength", path, 0.0), cx=_num(plug, "Cx", path, 0.0),
        cy=_num(plug, "Cy", path, 0.0))


def laser_spec(path: str | Path | None = None) -> LaserSpec:
    """The laser of ``rrbot.gazebo`` (or ``path``) with its gazebo_ros (gpu_)laser plugin.

    Raises
    ------
    ParamsError
        One line if the file is unreadable or the laser is incomplete.
    """
    path, root = _root(path)
    link, s = _sensor(root, ("gpu_ray", "ray"), path)
    hor = s.find("ray/scan/horizontal")
    rng = s.find("ray/range")
    noise = s.find("ray/noise")
    if hor is None or rng is None:
        raise ParamsError(f"{path}: laser {s.get('name')!r} lacks <ray><scan><horizontal> or "
                          "<ray><range>")
    plug = _plugin(s, ("libgazebo_ros_gpu_laser.so", "libgazebo_ros_laser.so"), path)
    spec = LaserSpec(
        name=s.get("name", "laser"), sensor_type=s.get("type", "ray"), link=link,
        pose=_pose(s, path), update_rate=_num(s, "update_rate", path, 0.0),
        samples=int(_num(hor, "samples", path)), resolution=_num(hor, "resolution", path, 1.0),
        min_angle=_num(hor, "min_angle", path, 0.0), max_angle=_num(hor, "max_angle", path, 0.0),
        range_min=_num(rng, "min", path), range_max=_num(rng, "max", path),
        range_resolution=_num(rng, "resolution", path, 0.0),
        noise_mean=_num(noise, "mean", path, 0.0) if noise is not None else 0.0,
        noise_std=_num(noise, "stddev", path, 0.0) if noise is not None else 0.0,
        topic=_topic(_text(plug, "topicName", path, "/world")), frame_id=_frame(plug, path))
    if not 0 <= spec.range_min < spec.range_max:
        raise ParamsError(f"{path}: laser range min {spec.range_min:g} / max "
                          f"{spec.range_max:g} m must satisfy 0 <= min < max")
    return spec
