"""``/rrbot/camera1/image_raw`` + ``camera_info``: the URDF's camera rendered offscreen by MuJoCo.

MuJoCo fixes its GL backend when it is first imported, and ``rrbot ros``
imported it (without offscreen GL) for the physics, so the pixels are made in
a child process, ``python -m rrbot_lab.ros.camera JOB.json`` (no ROS in it).
As :mod:`rrbot_lab.report.video` does, it runs with ``MUJOCO_GL`` and
``PYOPENGL_PLATFORM`` set to a backend of
:data:`~rrbot_lab.report.video.GL_BACKENDS` (``MUJOCO_GL`` first when it names
one); when a backend fails to make a renderer the child re-executes itself
with the next one, and when none works it says so in one line and exits (the
rest of ``rrbot ros`` carries on without images). The child starts when the
first subscriber to either topic connects, and runs at niceness +:data:`NICE`:
on a busy CPU frames are dropped (stamps stay on the schedule) before the
simulator falls behind real time.

The simulator's ``/gazebo`` node advertises both topics, as Gazebo does (the
plugin lives in gzserver). It decides *when* (the sensor's ``update_rate`` in
sim time, see :mod:`rrbot_lab.ros.sensors`) and, while someone subscribes,
writes ``(stamp, q1, q2)`` records to the child's stdin, never waiting; the
child renders the newest record it has (older ones are dropped, as Gazebo's
rendering thread drops frames it cannot keep up with) and writes ``stamp`` +
pixels to its stdout; a thread of the simulator publishes them, so the image's
``header.stamp`` is the sim time of the pose it shows.

What gazebo_ros_camera.cpp / gazebo_ros_camera_utils.cpp publish, reproduced:

* ``sensor_msgs/Image``: ``encoding`` from ``<format>`` (R8G8B8 → ``rgb8``),
  ``step`` = 3·width, row 0 at the top, ``frame_id`` = ``<frameName>``;
* ``sensor_msgs/CameraInfo`` with the same stamp, only alongside an image,
  K/R/P/D from :meth:`~rrbot_lab.ros.sensor_specs.CameraSpec.intrinsics`;
* rendering only while either topic has a subscriber (ImageConnect activates
  the sensor; without subscribers nothing is published);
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
import threading
from pathlib import Path

__all__ = ["FRAME", "NICE", "RECORD", "CameraProcess", "camera_info_message", "main"]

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


#: a frame on the child's stdout: sim time s, then height·width·3 bytes of rgb8
FRAME = struct.Struct("<d")


class CameraProcess:
    """The camera as the simulator runs it: ROS publishers here, pixels from a child.

    Parameters
    ----------
    spec : CameraSpec
        The camera (topics, size, intrinsics).
    scene_xml : str
        The sensor scene (:meth:`SensorScene.to_xml`), with the camera.
    gazebo : path, optional
        The rrbot.gazebo the child reads the camera from (default the shipped one).
    seed : int, optional
        Noise seed.
    work : Path
        A private folder for the job file.

    Notes
    -----
    Construct after ``rospy.init_node``, and call :meth:`feed` from the thread that
    lives as long as the child should (the simulator's main thread): the child is
    started there, on the first feed after a subscriber connects, and dies with it
    (``PR_SET_PDEATHSIG`` follows the thread that started it).
    """

    def __init__(self, spec, scene_xml: str, *, gazebo: str | None, seed: int | None,
                 work: Path) -> None:
        import rospy
        from sensor_msgs.msg import CameraInfo, Image

        self.spec = spec
        work.mkdir(parents=True, exist_ok=True)
        (work / "scene.xml").write_text(scene_xml)
        self._job = work / "camera.json"
        self._job.write_text(json.dumps({"scene": str(work / "scene.xml"), "gazebo": gazebo,
                                         "seed": seed}))
        self._rospy, self._Image = rospy, Image
        self.pub_img = rospy.Publisher(spec.image_topic, Image, queue_size=2)
        self.pub_info = rospy.Publisher(spec.info_topic, CameraInfo, queue_size=2)
        self.proc: subprocess.Popen | None = None
        self._fd = -1
        self._reader: threading.Thread | None = None
        self.sent = 0
        self.dropped = 0  # records the pipe had no room for (the child is far behind)
        self.published = 0
        self.failed = False  # the child exited (it said why on stderr)

    def wanted(self) -> bool:
        """gazebo_ros_camera renders only while image_raw or camera_info has a subscriber."""
        return self.pub_img.get_num_connections() > 0 or self.pub_info.get_num_connections() > 0

    def _start(self) -> None:
        from .procs import PARENT_ENV

        backends = _backends()
        env = dict(os.environ)
        env.update({PARENT_ENV: str(os.getpid()), "MUJOCO_GL": backends[0],
                    "PYOPENGL_PLATFORM": backends[0], "RRBOT_GL_LEFT": ",".join(backends[1:])})
        self.proc = subprocess.Popen([sys.executable, "-m", "rrbot_lab.ros.camera",
                                      str(self._job)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, env=env, start_new_session=True)
        self._fd = self.proc.stdin.fileno()
        os.set_blocking(self._fd, False)
        self._reader = threading.Thread(target=self._publish_frames, name="camera1",
                                        daemon=True)
        self._reader.start()

    def feed(self, stamp: float, q) -> None:
        """Hand the pose at sim time ``stamp`` to the renderer, if anyone looks (never blocks)."""
        if self.failed or not self.wanted():
            return
        if self.proc is None:
            self._start()
        try:
            os.write(self._fd, RECORD.pack(stamp, float(q[0]), float(q[1])))
            self.sent += 1
        except BlockingIOError:
            self.dropped += 1
        except OSError:  # BrokenPipeError: the child is gone
            self.failed = True

    def _publish_frames(self) -> None:
        """Reader thread: each frame of the child's stdout → Image + CameraInfo."""
        from .stamps import sim_stamp

        spec = self.spec
        size = spec.height * spec.width * 3
        out = self.proc.stdout
        while True:
            head = out.read(FRAME.size)
            data = out.read(size) if len(head) == FRAME.size else b""
            if len(data) != size:
                self.failed = True  # EOF: the child exited
                return
            (stamp,) = FRAME.unpack(head)
            t = sim_stamp(stamp)
            img = self._Image()
            img.header.stamp = t
            img.header.frame_id = spec.frame_id
            img.height, img.width = spec.height, spec.width
            img.encoding = spec.encoding
            img.is_bigendian = 0
            img.step = spec.width * 3
            img.data = data
            try:
                self.pub_img.publish(img)
                self.pub_info.publish(camera_info_message(spec, t))
                self.published += 1
            except self._rospy.ROSException:  # shutting down
                return

    def close(self) -> None:
        """Stop the child (idempotent): end of input, then SIGTERM, then SIGKILL.

        Not SIGINT: a Python child still importing would print a KeyboardInterrupt
        traceback; SIGTERM's default action ends it silently.
        """
        import signal

        from .procs import stop_process

        self.failed = True
        for pub in (self.pub_img, self.pub_info):
            pub.unregister()
        proc, self.proc = self.proc, None
        if proc is None:
            return
        try:
            proc.stdin.close()  # the child's loop sees EOF and returns
        except OSError:
            pass
        try:
            proc.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait(timeout=2.0)
            except (ProcessLookupError, PermissionError, subprocess.TimeoutExpired):
                pass
        stop_process(proc, grace=0.0)  # whatever is left in its group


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
    """MuJoCo, the scene, its renderer and the noise."""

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
            # the next backend (same pid: still dies with the simulator)
            env = dict(os.environ, MUJOCO_GL=left[0], PYOPENGL_PLATFORM=left[0],
                       RRBOT_GL_LEFT=",".join(left[1:]))
            os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], env)
        print(f"rrbot ros: camera off: no offscreen OpenGL for MuJoCo (last tried {tried}: "
              f"{' '.join(str(exc).split())[:160]})", file=sys.stderr, flush=True)
        raise SystemExit(_EXIT_NO_GL) from None


def _loop(render: _Render, fd_in: int, out) -> None:
    """Read pose records from ``fd_in`` until EOF; render the newest, write stamp + pixels."""
    buf = b""
    size = RECORD.size
    while True:
        chunk = os.read(fd_in, 1 << 16)
        if not chunk:
            return  # the simulator closed the pipe: it is exiting
        buf += chunk
        n = len(buf) // size
        if n == 0:
            continue
        stamp, q1, q2 = RECORD.unpack_from(buf, (n - 1) * size)  # the newest pose
        buf = buf[n * size:]
        pixels = render.pixels((q1, q2))
        out.write(FRAME.pack(stamp))
        out.write(memoryview(pixels).cast("B"))
        out.flush()


def main(argv: list[str] | None = None) -> int:
    """The renderer: ``python -m rrbot_lab.ros.camera JOB.json`` (poses in, frames out)."""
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
        _loop(_Render(spec, job), sys.stdin.buffer.fileno(), sys.stdout.buffer)
    except (KeyboardInterrupt, BrokenPipeError):  # stopped, or the simulator is gone
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
