"""``/rrbot/camera1/image_raw`` + ``camera_info``: the URDF's camera rendered offscreen by MuJoCo.

MuJoCo fixes its GL backend when it is first imported, and ``rrbot ros``
imported it (without offscreen GL) for the physics, so the camera renders in
a child process, ``python -m rrbot_lab.ros.camera JOB.json``, a ROS node
``/gazebo/camera1`` of its own. As :mod:`rrbot_lab.report.video` does, it
runs with ``MUJOCO_GL`` and ``PYOPENGL_PLATFORM`` set to a backend of
:data:`~rrbot_lab.report.video.GL_BACKENDS` (``MUJOCO_GL`` first when it names
one); when a backend fails to make a renderer the child re-executes itself with
the next one, and when none works it says so in one line and exits (the rest
of ``rrbot ros`` carries on without a camera). The process runs at
niceness +:data:`NICE`: on a busy CPU frames are dropped (stamps stay on the
schedule) before the simulator falls behind real time.

The simulator decides *when* (the sensor's ``update_rate`` in sim time, see
:mod:`rrbot_lab.ros.sensors`) and writes ``(stamp, q1, q2)`` records to the
child's stdin, never waiting; the child renders the newest record it has
(older ones are dropped, as Gazebo's rendering thread drops frames it cannot
keep up with), so the image's ``header.stamp`` is the sim time of the pose
it shows.

What gazebo_ros_camera.cpp / gazebo_ros_camera_utils.cpp publish, reproduced:

* ``sensor_msgs/Image``: ``encoding`` from ``<format>`` (R8G8B8 → ``rgb8``),
  ``step`` = 3·width, row 0 at the top, ``frame_id`` = ``<frameName>``;
* ``sensor_msgs/CameraInfo`` with the same stamp, only alongside an image,
  K/R/P/D from :meth:`~rrbot_lab.ros.sensor_specs.CameraSpec.intrinsics`;
* rendering only while either topic has a subscriber (ImageConnect activates
  the sensor; without subscribers nothing is published); MuJoCo and the GL
  context are set up on the first subscriber, so an unwatched camera costs a
  sleeping rospy process;
* ``<noise>``: one Gaussian sample N(mean, stddev) per pixel and frame, added
  to each of its colour channels in [0, 1], clamped, quantized to 8 bits.
  The samples come from a bank of seeded normals read at a random offset each
  frame (Gazebo's camera noise is likewise a shader pass fed three random
  offsets per render: gazebo-classic ``gazebo/sensors/GaussianNoiseModel.cc``,
  GaussianNoiseCompositorListener); drawing 640 000 fresh normals per frame
  would cost about as much as the rendering.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

__all__ = ["CameraProcess", "RECORD", "camera_info_message", "main"]

#: one pose record on the child's stdin: sim time s, q1 rad, q2 rad (little-endian doubles)
RECORD = struct.Struct("<3d")
#: niceness added to the camera process (rendering yields to the simulator on a busy CPU)
NICE = 5
_EXIT_NO_GL = 3


def _backends() -> list[str]:
    """GL backends in the order :mod:`rrbot_lab.report.video` tries them."""
    from ..report.video import GL_BACKENDS

    env_gl = os.environ.get("MUJOCO_GL", "").strip().lower()
    return list(dict.fromkeys(([env_gl] if env_gl in GL_BACKENDS else []) + list(GL_BACKENDS)))


class CameraProcess:
    """The camera child process, seen from the simulator.

    Parameters
    ----------
    scene_xml : str
        The sensor scene (:meth:`SensorScene.to_xml`), with the camera.
    gazebo : path, optional
        The rrbot.gazebo the camera spec is read from (default the shipped one).
    seed : int, optional
        Noise seed.
    work : Path
        A private folder for the job file.
    env : dict, optional
        Environment of the child (default ``os.environ``).
    """

    def __init__(self, scene_xml: str, *, gazebo: str | None, seed: int | None, work: Path,
                 env: dict[str, str] | None = None) -> None:
        from .procs import PARENT_ENV

        work.mkdir(parents=True, exist_ok=True)
        (work / "scene.xml").write_text(scene_xml)
        job = work / "camera.json"
        job.write_text(json.dumps({"scene": str(work / "scene.xml"), "gazebo": gazebo,
                                   "seed": seed}))
        backends = _backends()
        env = dict(os.environ if env is None else env)
        env.update({PARENT_ENV: str(os.getpid()), "MUJOCO_GL": backends[0],
                    "PYOPENGL_PLATFORM": backends[0], "RRBOT_GL_LEFT": ",".join(backends[1:]),
                    "ROS_NAMESPACE": "/gazebo"})
        # started from the simulator's main thread: PR_SET_PDEATHSIG follows that thread
        self.proc = subprocess.Popen([sys.executable, "-m", "rrbot_lab.ros.camera", str(job)],
                                     stdin=subprocess.PIPE, env=env, start_new_session=True)
        self._fd = self.proc.stdin.fileno()
        os.set_blocking(self._fd, False)
        self.sent = 0
        self.dropped = 0  # records the pipe had no room for (the child is far behind)
        self.alive = True

    def feed(self, stamp: float, q) -> None:
        """Hand the pose at sim time ``stamp`` to the renderer (never blocks)."""
        if not self.alive:
            return
        try:
            os.write(self._fd, RECORD.pack(stamp, float(q[0]), float(q[1])))
            self.sent += 1
        except BlockingIOError:
            self.dropped += 1
        except (BrokenPipeError, OSError):
            self.alive = False  # the child exited (it said why on stderr)

    def close(self) -> None:
        """Stop the child (idempotent): end of input, then SIGTERM, then SIGKILL.

        Not SIGINT: a Python child still importing would print a KeyboardInterrupt
        traceback; SIGTERM's default action ends it silently.
        """
        import signal

        from .procs import stop_process

        self.alive = False
        try:
            self.proc.stdin.close()  # the child's loop sees EOF and returns
        except OSError:
            pass
        try:
            self.proc.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
                self.proc.wait(timeout=2.0)
            except (ProcessLookupError, PermissionError, subprocess.TimeoutExpired):
                pass
        stop_process(self.proc, grace=0.0)  # whatever is left in its group


def camera_info_message(spec, stamp):
    """sensor_msgs/CameraInfo as gazebo_ros_camera_utils.cpp fills it (``stamp``: rospy.Time)."""
    from sensor_msgs.msg import CameraInfo

    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = spec.frame_id
    msg.width, msg.height = spec.width, spec.height
    msg.distortion_model = "plumb_bob"
    intr = spec.intrinsics()
    msg.D, msg.K, msg.R, msg.P = intr["D"], intr["K"], intr["R"], intr["P"]
    return msg


# ----- the child ----------------------------------------------------------------------------
class _Noise:
    """Per-pixel Gaussian noise in 8-bit units from a seeded bank, at a random offset per frame.

    The bank holds each pixel's sample three times (one per channel, contiguous),
    so a frame is one add, one clip and one cast over flat arrays (~2 ms at 800×800).
    """

    def __init__(self, spec, seed: int | None) -> None:
        import numpy as np

        self._np = np
        self.rng = np.random.default_rng(seed)
        self.shape = (spec.height, spec.width, 3)
        self.n = spec.height * spec.width
        self.on = spec.noise_std > 0 or spec.noise_mean != 0
        if self.on:
            z = self.rng.normal(spec.noise_mean, spec.noise_std, 2 * self.n)
            self.bank = np.repeat(np.rint(z * 255.0).astype(np.int16), 3)
            self.buf = np.empty(3 * self.n, dtype=np.int16)

    def apply(self, img):
        """``img`` (height, width, 3) uint8 plus this frame's noise, clamped to 0…255."""
        if not self.on:
            return img
        np = self._np
        k = 3 * int(self.rng.integers(0, self.n))
        np.add(img.reshape(-1), self.bank[k:k + 3 * self.n], out=self.buf, dtype=np.int16)
        np.clip(self.buf, 0, 255, out=self.buf)
        return self.buf.astype(np.uint8).reshape(self.shape)


class _Render:
    """MuJoCo, the scene, its renderer and the noise (made on the first subscriber)."""

    def __init__(self, spec, job: dict) -> None:
        import mujoco  # MUJOCO_GL is set: it picks the backend now

        from .sensor_scene import SensorScene

        self.spec = spec
        self.scene = SensorScene(xml=Path(job["scene"]).read_text(), camera=spec)
        self.renderer = _renderer(self.scene, spec)
        self.noise = _Noise(spec, job["seed"])
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = 1  # every geom, the laser's housing (SELF_GROUP) too

    def pixels(self, q):
        """The noisy (height, width, 3) uint8 image of joint positions ``q``."""
        from .sensor_scene import CAMERA_NAME

        self.scene.pose(q)
        self.renderer.update_scene(self.scene.data, camera=CAMERA_NAME, scene_option=self.option)
        return self.noise.apply(self.renderer.render())


def _renderer(scene, spec):
    import mujoco

    try:
        return mujoco.Renderer(scene.model, height=spec.height, width=spec.width)
    except Exception as exc:  # any GL failure: try the next backend
        left = [b for b in os.environ.get("RRBOT_GL_LEFT", "").split(",") if b]
        tried = os.environ.get("MUJOCO_GL", "?")
        if left:
            # the next backend, rendering set up before ROS this time
            env = dict(os.environ, MUJOCO_GL=left[0], PYOPENGL_PLATFORM=left[0],
                       RRBOT_GL_LEFT=",".join(left[1:]), RRBOT_CAMERA_EAGER="1")
            os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], env)
        print(f"rrbot ros: camera off: no offscreen OpenGL for MuJoCo (last tried {tried}: "
              f"{' '.join(str(exc).split())[:160]})", file=sys.stderr, flush=True)
        raise SystemExit(_EXIT_NO_GL) from None


class _CameraNode:
    """The child's ROS side: publishers, the render of one pose, the read loop."""

    def __init__(self, spec, job: dict, render: _Render | None) -> None:
        import rospy
        from sensor_msgs.msg import CameraInfo, Image

        self.spec, self.job, self.render = spec, job, render
        self.rospy, self.Image = rospy, Image
        rospy.init_node(spec.name, anonymous=False, disable_signals=True)
        self.pub_img = rospy.Publisher(spec.image_topic, Image, queue_size=2)
        self.pub_info = rospy.Publisher(spec.info_topic, CameraInfo, queue_size=2)
        self.encoding = spec.encoding

    def wanted(self) -> bool:
        """gazebo_ros_camera renders only while image_raw or camera_info has a subscriber."""
        return self.pub_img.get_num_connections() > 0 or self.pub_info.get_num_connections() > 0

    def publish(self, stamp: float, q) -> None:
        """Render the pose ``q`` and publish image + camera_info stamped ``stamp`` (sim s)."""
        if self.render is None:  # MuJoCo and GL only once someone looks (cheap start-up)
            self.render = _Render(self.spec, self.job)
        spec = self.spec
        pixels = self.render.pixels(q)
        from .laser import sim_stamp

        t = sim_stamp(stamp)
        img = self.Image()
        img.header.stamp = t
        img.header.frame_id = spec.frame_id
        img.height, img.width = spec.height, spec.width
        img.encoding = self.encoding
        img.is_bigendian = 0
        img.step = spec.width * pixels.shape[2]
        img.data = pixels.tobytes()
        self.pub_img.publish(img)
        self.pub_info.publish(camera_info_message(spec, t))

    def loop(self, fd: int) -> None:
        """Read pose records from ``fd`` until EOF; render the newest whenever wanted."""
        buf = b""
        size = RECORD.size
        while not self.rospy.is_shutdown():
            try:
                chunk = os.read(fd, 1 << 16)
            except OSError:
                break
            if not chunk:
                break  # the simulator closed the pipe: it is exiting
            buf += chunk
            n = len(buf) // size
            if n == 0:
                continue
            stamp, q1, q2 = RECORD.unpack_from(buf, (n - 1) * size)  # the newest pose
            buf = buf[n * size:]
            if self.wanted():
                self.publish(stamp, (q1, q2))


def main(argv: list[str] | None = None) -> int:
    """The camera node: ``python -m rrbot_lab.ros.camera JOB.json`` (records on stdin)."""
    from .procs import die_with_parent
    from .sensor_specs import camera_spec

    die_with_parent()
    try:
        os.nice(NICE)  # the physics loop wins the CPU: frames drop before real time does
    except OSError:
        pass
    argv = sys.argv[1:] if argv is None else argv
    job = json.loads(Path(argv[0]).read_text())
    spec = camera_spec(job["gazebo"])
    try:
        render = _Render(spec, job) if os.environ.get("RRBOT_CAMERA_EAGER") == "1" else None
        node = _CameraNode(spec, job, render)
        node.loop(sys.stdin.buffer.fileno())
    except KeyboardInterrupt:  # stop_process sends SIGINT, maybe while still starting
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
