"""``/rrbot/laser/scan``: the hokuyo of ``rrbot.gazebo`` as MuJoCo ray casts.

What Gazebo 11's ``gpu_ray`` sensor and gazebo_ros_gpu_laser.cpp publish,
reproduced here:

* one range per ray, ``samples × resolution`` rays from ``min_angle`` to
  ``max_angle`` about the sensor's z axis, starting along its x axis, in the
  sensor frame's xy plane (``hokuyo_link`` + ``<pose>``);
* a ray measures the distance to the first surface at or beyond
  ``range_min`` (the laser camera's near clip); the rays are cast with
  ``mujoco.mj_multiRay`` against every geom of the sensor scene (the links'
  boxes, the 2 m pole and the 100 m ground plane of rrbot.world) except the
  sensor's own housing (:data:`~rrbot_lab.ros.sensor_scene.SELF_GROUP`, inside
  ``range_min``);
* GpuRaySensor::UpdateImpl then masks per REP 117: a range ≥ ``range_max``
  (or no hit) is +inf, a range ≤ ``range_min`` is −inf, anything between gets
  the Gaussian noise N(mean, stddev) and is clamped to [min, max]. The
  declared ``<range><resolution>`` is not applied (Gazebo does not quantize);
* message: ``angle_min/max/increment`` as above, ``time_increment = 0``,
  ``scan_time = 0``, ``range_min/max``, intensities all 0 (no laser_retro in
  the URDF), ``header.frame_id`` = ``<frameName>``, ``header.stamp`` = the sim
  time of the measurement;
* published only while someone subscribes (the plugin connects to the
  sensor's Gazebo topic only then, and the sensor is inactive otherwise).

The noise generator is a seeded ``numpy.random.Generator`` (``rrbot ros
--seed``).
"""

from __future__ import annotations

import numpy as np

from .sensor_scene import LASER_SITE, SELF_GROUP, SensorScene
from .sensor_specs import LaserSpec
from .stamps import sim_stamp

__all__ = ["LaserScanner", "mask_ranges", "sim_stamp"]




def mask_ranges(true: np.ndarray, spec: LaserSpec, rng: np.random.Generator | None) -> np.ndarray:
    """Gazebo's REP 117 masking and noise of true ranges (m; inf for no hit).

    Parameters
    ----------
    true : ndarray
        Distances from the sensor origin to the hit, m (``inf`` where nothing is hit).
    spec : LaserSpec
        Range limits and noise.
    rng : numpy.random.Generator, optional
        Noise source; None: no noise.

    Returns
    -------
    ndarray
        float32 ranges as GpuRaySensor::UpdateImpl sets them.
    """
    r = np.asarray(true, dtype=float).copy()
    far = r >= spec.range_max
    near = r <= spec.range_min
    mid = ~(far | near)
    if rng is not None and (spec.noise_std > 0 or spec.noise_mean != 0):
        r[mid] += rng.normal(spec.noise_mean, spec.noise_std, int(mid.sum()))
        r[mid] = np.clip(r[mid], spec.range_min, spec.range_max)
    r[far] = np.inf
    r[near] = -np.inf
    return r.astype(np.float32)


class LaserScanner:
    """Ray casts of one laser in a :class:`SensorScene` (the scene must have its site).

    Parameters
    ----------
    scene : SensorScene
        Built with this ``spec`` as its laser.
    spec : LaserSpec
        The sensor.
    seed : int, optional
        Noise seed.
    noise : bool
        Add the declared Gaussian noise (default True).
    """

    def __init__(self, scene: SensorScene, spec: LaserSpec, *, seed: int | None = None,
                 noise: bool = True) -> None:
        import mujoco

        self.scene, self.spec = scene, spec
        self._mujoco = mujoco
        self._site = int(mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_SITE, LASER_SITE))
        if self._site < 0:
            raise ValueError("the sensor scene has no laser site (build it with laser=spec)")
        a = np.asarray(spec.angles())
        self._local = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)  # sensor frame
        self._groups = np.ones(6, dtype=np.uint8)
        self._groups[SELF_GROUP] = 0
        self._geomid = np.zeros(len(a), dtype=np.int32)
        self._dist = np.zeros(len(a), dtype=float)
        self._rng = np.random.default_rng(seed) if noise else None

    def true_ranges(self, q) -> np.ndarray:
        """Noise-free distances, m, for joint positions ``q`` (inf: nothing within range_max)."""
        self.scene.pose(q)
        d = self.scene.data
        R = d.site_xmat[self._site].reshape(3, 3)
        origin = d.site_xpos[self._site].copy()
        vec = np.ascontiguousarray((self._local @ R.T).reshape(-1))
        self._mujoco.mj_multiRay(self.scene.model, d, origin, vec, self._groups, 1, -1,
                                 self._geomid, self._dist, None, len(self._dist),
                                 self.spec.range_max)
        r = self._dist.copy()
        r[self._geomid < 0] = np.inf
        return r

    def ranges(self, q) -> np.ndarray:
        """The published ranges (masked, noisy) for joint positions ``q``."""
        return mask_ranges(self.true_ranges(q), self.spec, self._rng)

    def message(self, q, stamp: float):
        """A sensor_msgs/LaserScan for ``q`` at sim time ``stamp`` s."""
        from sensor_msgs.msg import LaserScan

        s = self.spec
        msg = LaserScan()
        msg.header.stamp = sim_stamp(stamp)
        msg.header.frame_id = s.frame_id
        msg.angle_min, msg.angle_max = s.min_angle, s.max_angle
        msg.angle_increment = s.angle_increment
        msg.time_increment = 0.0  # instantaneous simulator scan (gazebo_ros_gpu_laser.cpp)
        msg.scan_time = 0.0
        msg.range_min, msg.range_max = s.range_min, s.range_max
        msg.ranges = self.ranges(q).tolist()
        msg.intensities = [0.0] * s.count
        return msg
