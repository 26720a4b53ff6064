"""tf, camera, laser and /rosout_agg of `rrbot ros`, seen by real system-python ROS clients.

One simulator for the module, started the way a user starts it (``rrbot ros``
with no master running: it brings its own master, ``rosout``,
``robot_state_publisher`` and the camera process), at RTF 1 with seeded
sensor noise. One probe client (``ros_sensor_probe.py``, /usr/bin/python3
with a real ``tf2_ros.TransformListener``) poses the arm with
``/gazebo/set_model_configuration`` (holding it with gravity-compensating
efforts) and records what the sensors publish; the tests compare that with

* forward kinematics computed here from the URDF's joint origins (numpy,
  not MuJoCo, not KDL) for tf;
* the pinhole camera model (focal length from the declared horizontal field
  of view, gazebo_ros_camera_utils.cpp) for camera_info and for the row where
  the 100 m × 100 m ground plane of rrbot.world meets the sky in the image;
* ray–box / ray–plane intersections computed here (slab method) against the
  URDF's collision boxes and the ground plane for the laser.

The sensor numbers (rates, resolution, noise …) are read here from
``docs/reference/rrbot/rrbot.gazebo`` (the upstream file) with ElementTree;
what the Gazebo plugins make of them is ``docs/references.md#rrbot-sensors``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from ros_support import SYSTEM_PYTHON, Proc, require_ros, wait_until

pytestmark = [pytest.mark.ros, pytest.mark.filterwarnings("ignore::DeprecationWarning:rospy")]

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "src" / "rrbot_lab" / "assets" / "rrbot.urdf"
GAZEBO = ROOT / "docs" / "reference" / "rrbot" / "rrbot.gazebo"
PROBE = Path(__file__).with_name("ros_sensor_probe.py")
COURSE = Path(__file__).with_name("ros_course_numpy_client.py")
#: the poses the probe visits (rad): upright; camera pitched down 0.3 rad; link3 folded
#: down beside the pole (the scan plane cuts the pole); tilted so the scan sweeps the ground
CONFIGS = [(0.0, 0.0), (0.3, 0.0), (0.0, math.pi), (0.6, 0.3)]
SEED = 7
#: /clock comes every 10 ms of sim time (gazebo_ros' pub_clock_frequency 100 Hz): a stamp is
#: at most this far ahead of the newest /clock a client has
CLOCK_NS = 10_000_000


# ----- independent models -------------------------------------------------------------------
def rpy(r: float, p: float, y: float) -> np.ndarray:
    """URDF rpy: R = Rz(y) Ry(p) Rx(r)."""
    cx, sx, cy, sy, cz, sz = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), \
        math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def axis_angle(axis, a: float) -> np.ndarray:
    """Rodrigues' rotation about unit ``axis`` by ``a`` rad."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def _floats(text: str | None, n: int = 3) -> list[float]:
    return [float(v) for v in text.split()] if text else [0.0] * n


def urdf_fk(q: tuple[float, float]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World pose (p, R) of every URDF link at joint1, joint2 = q, from the joint origins."""
    root = ET.parse(URDF).getroot()
    joints = {j.find("child").get("link"): j for j in root.findall("joint")}
    qs = {"joint1": q[0], "joint2": q[1]}
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = {"world": (np.zeros(3), np.eye(3))}

    def pose(link: str):
        if link not in poses:
            j = joints[link]
            pp, Rp = pose(j.find("parent").get("link"))
            o = j.find("origin")
            xyz = np.array(_floats(o.get("xyz") if o is not None else None))
            R = rpy(*_floats(o.get("rpy") if o is not None else None))
            if j.get("type") in ("continuous", "revolute"):
                R = R @ axis_angle(_floats(j.find("axis").get("xyz")), qs[j.get("name")])
            poses[link] = (pp + Rp @ xyz, Rp @ R)
        return poses[link]

    for link in joints:
        pose(link)
    return poses


def quat_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Rotation matrix of a unit quaternion."""
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def collision_boxes(q) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """(link, centre, R, half sizes) of every URDF collision box at q."""
    fk = urdf_fk(q)
    out = []
    for link in ET.parse(URDF).getroot().findall("link"):
        for col in link.findall("collision"):
            box = col.find("geometry/box")
            if box is None:
                continue
            p, R = fk[link.get("name")]
            o = col.find("origin")
            c = p + R @ np.array(_floats(o.get("xyz") if o is not None else None))
            Rb = R @ rpy(*_floats(o.get("rpy") if o is not None else None))
            out.append((link.get("name"), c, Rb, np.array(_floats(box.get("size"))) / 2))
    return out


def ray_box(o, D, c, R, h) -> np.ndarray:
    """Entry distances of the rays o + t D[i] into a box (inf where missed; slab method)."""
    ol, Dl = R.T @ (o - c), D @ R  # origin and directions in the box frame
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-h - ol) / Dl, (h - ol) / Dl
    lo = np.nanmax(np.minimum(t1, t2), axis=1)
    hi = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((lo <= hi) & (lo >= 0), lo, np.inf)


def expected_scan(q, gz: dict) -> np.ndarray:
    """True ranges (m) the hokuyo measures at q: first surface beyond range_min, inf beyond max.

    Surfaces: every URDF collision box except the laser's own housing (inside range_min:
    asserted), and rrbot.world's ground plane z = 0, 100 m × 100 m (model://ground_plane).
    """
    fk = urdf_fk(q)
    o, R = fk["hokuyo_link"]
    boxes = collision_boxes(q)
    own = [b for b in boxes if b[0] == "hokuyo_link"][0]
    assert np.linalg.norm(own[3][:2]) < gz["range_min"]  # the housing is within the near clip
    n = int(gz["samples"] * gz["resolution"])
    angles = gz["min_angle"] + np.arange(n) * (gz["max_angle"] - gz["min_angle"]) / (n - 1)
    D = np.stack([np.cos(angles), np.sin(angles), np.zeros(n)], axis=1) @ R.T  # world
    best = np.full(n, np.inf)
    for link, c, Rb, h in boxes:
        if link != "hokuyo_link":
            best = np.minimum(best, ray_box(o, D, c, Rb, h))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(D[:, 2] < 0, -o[2] / D[:, 2], np.inf)  # the ground plane
    x, y = o[0] + t * D[:, 0], o[1] + t * D[:, 1]
    inside = np.isfinite(t) & (np.abs(x) <= 50) & (np.abs(y) <= 50)
    best = np.minimum(best, np.where(inside, t, np.inf))
    return np.where((best > gz["range_min"]) & (best < gz["range_max"]), best, np.inf)


def gazebo_numbers() -> dict:
    """The sensors' numbers from the upstream rrbot.gazebo (ElementTree, not the package)."""
    root = ET.parse(GAZEBO).getroot()
    cam = root.find(".//sensor[@type='camera']")
    ray = root.find(".//sensor[@type='gpu_ray']")
    f = lambda el, path: float(el.find(path).text)  # noqa: E731
    return {"cam_rate": f(cam, "update_rate"), "hfov": f(cam, "camera/horizontal_fov"),
            "width": int(f(cam, "camera/image/width")),
            "height": int(f(cam, "camera/image/height")),
            "cam_noise": f(cam, "camera/noise/stddev"),
            "laser_rate": f(ray, "update_rate"),
            "samples": int(f(ray, "ray/scan/horizontal/samples")),
            "resolution": f(ray, "ray/scan/horizontal/resolution"),
            "min_angle": f(ray, "ray/scan/horizontal/min_angle"),
            "max_angle": f(ray, "ray/scan/horizontal/max_angle"),
            "range_min": f(ray, "ray/range/min"), "range_max": f(ray, "ray/range/max"),
            "laser_noise": f(ray, "ray/noise/stddev")}


def hold_torques(q) -> list[float]:
    """Efforts that hold the arm at q against gravity (the gazebo parameter set's g(q))."""
    from rrbot_lab.model.numeric import RobotModel

    return [float(v) for v in RobotModel("gazebo").g(np.asarray(q, float))]


# ----- the graph ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """`rrbot ros` on its own master (+ rosout, robot_state_publisher, camera); the env."""
    require_ros()
    from rrbot_lab.ros import msgs
    from rrbot_lab.ros.master import free_port, master_online
    from rrbot_lab.ros.procs import PARENT_ENV

    tmp = tmp_path_factory.mktemp("sensors")
    uri = f"http://127.0.0.1:{free_port()}"
    env = dict(os.environ, ROS_MASTER_URI=uri, ROS_IP="127.0.0.1", ROS_HOME=str(tmp / "home"),
               PYTHONUNBUFFERED="1", OPENBLAS_NUM_THREADS="1")
    env[PARENT_ENV] = str(os.getpid())
    env.pop("ROS_HOSTNAME", None)
    env["PYTHONPATH"] = os.pathsep.join([str(msgs.ensure_generated()),
                                         *filter(None, env.get("PYTHONPATH", "").split(":"))])
    sim = Proc([sys.executable, "-m", "rrbot_lab.ros.node", "--seed", str(SEED)], env=env,
               log_dir=tmp, name="sim")
    procs = [sim]
    try:
        wait_until(lambda: master_online(uri, timeout=0.2) or not sim.alive(), 30, "own master")
        import xmlrpc.client

        def ready():
            pubs, _, srvs = xmlrpc.client.ServerProxy(uri).getSystemState("/t")[2]
            topics = {t for t, _ in pubs}
            return ({"/tf_static", "/rosout_agg", "/rrbot/camera1/image_raw",
                     "/rrbot/laser/scan"} <= topics
                    and "/gazebo/set_model_configuration" in {s for s, _ in srvs})

        wait_until(lambda: not sim.alive() or ready(), 30, "the simulator's topics")
        assert sim.alive(), sim.stderr()[-800:]
        yield {"env": env, "tmp": tmp, "sim": sim, "uri": uri, "procs": procs}
    finally:
        for p in reversed(procs):
            p.stop(grace=5.0)


@pytest.fixture(scope="module")
def probe(graph):
    """What the probe client saw at :data:`CONFIGS` (JSON dict; images in files)."""
    cfg = graph["tmp"] / "probe.json"
    cfg.write_text(json.dumps({"configs": [{"q": list(q), "u": hold_torques(q)}
                                           for q in CONFIGS]}))
    out = graph["tmp"] / "probe"
    t0 = time.monotonic()
    proc = subprocess.run([SYSTEM_PYTHON, str(PROBE), str(cfg), str(out)], env=graph["env"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-1500:]
    res = json.loads(Path(f"{out}.json").read_text())
    res["_wall"] = time.monotonic() - t0
    res["_out"] = str(out)
    return res


def image(probe, key: str) -> np.ndarray:
    return np.load(f"{probe['_out']}.{key}.npy")


@pytest.fixture
def camera(probe, graph, require_gl):
    """The probe's results, after skipping (failing under RRBOT_REQUIRE_GL=1) without GL."""
    if not probe["img_stamps"]:
        said = [ln for ln in graph["sim"].stderr().splitlines() if "camera off" in ln]
        if said:
            require_gl(said[-1])
    return probe


def test_joint_states_stamps_are_exact_and_tf_keeps_every_one(probe):
    """joint_states at 50 Hz are stamped at whole multiples of 20 ms (Gazebo's integer
    common::Time); robot_state_publisher skips a stamp not after its last one, so a
    truncated stamp (rospy.Time.from_sec: 1 ns short for 137 of 500) cost /tf a quarter
    of the samples. Now /tf carries (nearly) every joint_states sample."""
    js = np.array(probe["js_stamps"], dtype=np.int64)
    assert js.size > 50
    assert np.all(js % 20_000_000 == 0), js[js % 20_000_000 != 0][:5]
    assert probe["tf_share_of_joint_states"] >= 0.95


# ----- tf -----------------------------------------------------------------------------------
def test_tf_matches_forward_kinematics_from_the_urdf(probe):
    for rec in probe["configs"]:
        assert rec["set_ok"]
        q = rec["tf_q"]  # joint_states at a stamp robot_state_publisher published
        assert rec["tf_stamp"] is not None
        fk = urdf_fk(q)
        for frame, tf in rec["tf"].items():
            assert not isinstance(tf, str), f"{frame}: {tf}"
            p, R = fk[frame]
            assert np.allclose(tf[:3], p, atol=1e-9), (frame, q, tf[:3], p)
            assert np.allclose(quat_matrix(*tf[3:]), R, atol=1e-9), (frame, q)
    # the poses really differ: link3's tip is 2.85 m up when upright, 1.05 m folded down
    z = {tuple(np.round(r["q_set"], 3)): r["tf"]["link3"][2] for r in probe["configs"]}
    assert z[(0.0, 0.0)] == pytest.approx(1.95 + 0.9, abs=1e-3)
    assert z[(0.0, 3.142)] == pytest.approx(1.95 + 0.9, abs=1e-3)  # joint 2 stays where it is


# ----- laser --------------------------------------------------------------------------------
def test_laser_scan_matches_ray_casts_against_the_scene(probe):
    gz = gazebo_numbers()
    n = int(gz["samples"] * gz["resolution"])
    finite_counts = {}
    for rec in probe["configs"]:
        assert rec["frame_id"] == "hokuyo_link"  # <frameName> of gazebo_ros_gpu_laser
        assert rec["angle_min"] == pytest.approx(gz["min_angle"], abs=1e-6)
        assert rec["angle_max"] == pytest.approx(gz["max_angle"], abs=1e-6)
        assert rec["angle_increment"] == pytest.approx(
            (gz["max_angle"] - gz["min_angle"]) / (n - 1), rel=1e-6)
        assert (rec["range_min"], rec["range_max"]) == pytest.approx(
            (gz["range_min"], gz["range_max"]))
        assert rec["n_intensities"] == n and rec["time_increment"] == 0
        got = np.array(rec["ranges"])
        want = expected_scan(rec["scan_q"], gz)
        assert got.shape == (n,)
        assert np.array_equal(np.isinf(got), np.isinf(want)), rec["q_set"]
        assert not np.any(got < 0)  # nothing inside range_min (no -inf)
        fin = np.isfinite(want)
        err = got[fin] - want[fin]
        # Gaussian noise σ = 0.01 m (seeded): every error within 5σ
        assert np.all(np.abs(err) <= 5 * gz["laser_noise"]), (rec["q_set"], np.abs(err).max())
        if fin.sum() > 100:
            assert np.std(err) == pytest.approx(gz["laser_noise"], rel=0.2)
        finite_counts[tuple(np.round(rec["q_set"], 3))] = int(fin.sum())
    # upright: the scan plane is horizontal 3.825 m up and sees nothing (all +inf, REP 117)
    assert finite_counts[(0.0, 0.0)] == 0
    # folded: the plane is 1.875 m up, 0.15 m from the pole's face: rays within
    # atan(0.05 / 0.15) of -90° hit it (~74 of 720)
    assert 60 <= finite_counts[(0.0, 3.142)] <= 80
    assert finite_counts[(0.6, 0.3)] > 600  # tilted 0.9 rad: the ground nearly everywhere


def test_laser_stamps_are_every_25_ms_of_sim_time(probe):
    gz = gazebo_numbers()
    period_ns = round(1e9 / gz["laser_rate"])
    s = np.array(probe["scan_stamps"], dtype=np.int64)
    assert len(s) > 20
    assert np.all(s % period_ns == 0)
    assert np.all(np.diff(s) > 0) and s[-1] <= probe["clock_end"] + CLOCK_NS


# ----- camera -------------------------------------------------------------------------------
def test_camera_info_as_gazebo_ros_camera_computes_it(camera):
    gz = gazebo_numbers()
    info = camera["camera_info"]
    f = gz["width"] / (2 * math.tan(gz["hfov"] / 2))  # gazebo_ros_camera_utils.cpp
    cx, cy = (gz["width"] + 1) / 2, (gz["height"] + 1) / 2
    assert f == pytest.approx(476.7014, abs=1e-4)
    assert info["K"] == pytest.approx([f, 0, cx, 0, f, cy, 0, 0, 1], abs=1e-9)
    assert info["P"] == pytest.approx([f, 0, cx, 0, 0, f, cy, 0, 0, 0, 1, 0], abs=1e-9)
    assert info["R"] == [1, 0, 0, 0, 1, 0, 0, 0, 1] and info["D"] == [0] * 5
    assert (info["width"], info["height"]) == (gz["width"], gz["height"])
    assert info["frame_id"] == "camera_link_optical" and info["distortion_model"] == "plumb_bob"
    assert info["stamp"] in camera["img_stamps"]  # published alongside an image


def ground_rows(q, gz) -> np.ndarray:
    """Pinhole model: which rows' centre rays (middle column) hit the 100 m × 100 m ground."""
    p, R = urdf_fk(q)["camera_link"]  # a Gazebo camera looks along its +x, +z up
    f = gz["width"] / (2 * math.tan(gz["hfov"] / 2))
    out = np.zeros(gz["height"], dtype=bool)
    for v in range(gz["height"]):  # row 0 at the top (sensor_msgs/Image)
        d = f * R[:, 0] - (v + 0.5 - gz["height"] / 2) * R[:, 2]
        if d[2] < 0:
            t = -p[2] / d[2]
            out[v] = abs(p[0] + t * d[0]) <= 50 and abs(p[1] + t * d[1]) <= 50
    return out


def test_camera_image_shows_the_scene_from_the_urdf_camera(camera):
    gz = gazebo_numbers()
    for rec in camera["configs"]:
        assert len(rec["images"]) == 2, rec["q_set"]
        for im in rec["images"]:
            assert (im["encoding"], im["frame_id"]) == ("rgb8", "camera_link_optical")
            assert (im["width"], im["height"], im["step"]) == (gz["width"], gz["height"],
                                                               3 * gz["width"])
            assert im["stamp"] - im["js_stamp"] < 20_000_000
            # held there (upright is unstable: the 1e-5 kg camera's offset tips it slowly)
            assert np.allclose(im["q"], rec["q_set"], atol=0.02)
    boundary = {}
    for rec in camera["configs"][:3]:
        img = image(camera, rec["images"][0]["key"])
        want = ground_rows(rec["images"][0]["q"], gz)  # the pose ≤ 20 ms before the image
        assert 50 < want.sum() < gz["height"] - 50  # sky and ground both in view
        col = img[:, gz["width"] // 2 - 1: gz["width"] // 2 + 2, :].astype(float).mean(axis=(1, 2))
        sky = np.median(col[~want])
        got = np.abs(col - sky) > 8  # noise σ ≈ 1.8 levels: the sky stays within 8
        assert np.sum(got != want) <= 2, (rec["q_set"], np.nonzero(got != want)[0])
        boundary[tuple(rec["q_set"])] = int(np.nonzero(np.diff(got.astype(int)))[0][0])
    # pitched down 0.3 rad the horizon moves up by ~f tan(0.3) ≈ 147 px; folded (rotated
    # by π about y) the camera is upside down: ground above, sky below
    assert boundary[(0.0, 0.0)] - boundary[(0.3, 0.0)] == pytest.approx(147, abs=12)
    assert ground_rows(CONFIGS[2], gz)[0] and not ground_rows(CONFIGS[2], gz)[-1]


def test_camera_image_changes_with_the_arm_well_above_noise(camera):
    gz = gazebo_numbers()
    a0, a1 = (image(camera, im["key"]).astype(float) for im in camera["configs"][0]["images"])
    b = image(camera, camera["configs"][1]["images"][0]["key"]).astype(float)
    same = np.abs(a0 - a1).mean()  # two frames of one pose: noise only
    moved = np.abs(a0 - b).mean()
    # per-pixel N(0, σ) added to [0, 1] colours: mean |difference| of two frames 2σ/√π · 255
    assert same == pytest.approx(2 * gz["cam_noise"] / math.sqrt(math.pi) * 255, rel=0.25)
    assert moved > 5 * same


def test_camera_stamps_follow_the_30_hz_schedule_of_sim_time(camera):
    gz = gazebo_numbers()
    s = np.array(camera["img_stamps"], dtype=np.int64)
    assert len(s) >= 10
    ms = s // 1_000_000
    assert np.all(s % 1_000_000 == 0)  # physics steps of 1 ms
    n = np.floor(ms * gz["cam_rate"] / 1000 + 1e-9)
    assert np.array_equal(np.ceil(n * 1000 / gz["cam_rate"] - 1e-9), ms)  # first step ≥ n/30 s
    assert np.all(np.diff(s) > 0) and s[-1] <= camera["clock_end"] + CLOCK_NS


# ----- rosout -------------------------------------------------------------------------------
def test_node_log_lines_reach_rosout_agg(probe):
    hits = probe["rosout"]
    assert hits, "no /rosout_agg message about the unknown joint"
    name, level, msg = hits[0]
    assert name == "/gazebo" and level == 4  # rosgraph_msgs/Log WARN
    assert "no_such_joint_probe" in msg


# ----- a course script with the system python and numpy ------------------------------------
def test_course_style_numpy_script_balances_the_arm(graph):
    from rrbot_lab.model.numeric import RobotModel

    A, B = RobotModel("course").jacobian(np.zeros(4), np.zeros(2))
    out = graph["tmp"] / "course.json"
    proc = subprocess.run([SYSTEM_PYTHON, str(COURSE), json.dumps(A.tolist()),
                           json.dumps(B.tolist()), str(out)], env=graph["env"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr[-1500:]
    res = json.loads(out.read_text())
    # Debian's python3-numpy under the system python, as on the course's Ubuntu
    assert res["numpy_file"].startswith("/usr/lib/python3/dist-packages/numpy")
    assert res["python"] == SYSTEM_PYTHON
    q_end = np.degrees(res["q_end"])
    assert res["samples"] > 100
    assert np.all(np.abs(q_end) < 1.0), q_end  # balanced upright from (5°, -5°)


# ----- in-process (no ROS): the sensor scene and the spec parser ---------------------------
def test_scene_camera_and_laser_frames_are_the_urdf_links():
    """MuJoCo's camera/site poses equal numpy FK of camera_link / hokuyo_link (no ROS)."""
    import mujoco

    from rrbot_lab.ros.sensor_scene import CAMERA_NAME, LASER_SITE, SensorScene
    from rrbot_lab.ros.sensor_specs import camera_spec, laser_spec

    scene = SensorScene(camera=camera_spec(), laser=laser_spec())
    cam = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA_NAME)
    site = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_SITE, LASER_SITE)
    for q in [(0.0, 0.0), (0.7, -1.9), (2.5, 1.1)]:
        scene.pose(q)
        fk = urdf_fk(q)
        p, R = fk["camera_link"]
        Rc = scene.data.cam_xmat[cam].reshape(3, 3)
        assert np.allclose(scene.data.cam_xpos[cam], p, atol=1e-9)
        # MuJoCo looks along its −z with +y up; Gazebo along the link's +x with +z up
        assert np.allclose(-Rc[:, 2], R[:, 0], atol=1e-9)
        assert np.allclose(Rc[:, 1], R[:, 2], atol=1e-9)
        p, R = fk["hokuyo_link"]
        assert np.allclose(scene.data.site_xpos[site], p, atol=1e-9)
        assert np.allclose(scene.data.site_xmat[site].reshape(3, 3), R, atol=1e-9)


def test_sensor_specs_read_rrbot_gazebo_and_bad_files_are_one_line(tmp_path):
    from rrbot_lab.errors import ParamsError
    from rrbot_lab.ros.sensor_scene import SensorScene
    from rrbot_lab.ros.sensor_specs import camera_spec, laser_spec

    gz = gazebo_numbers()
    cam, las = camera_spec(GAZEBO), laser_spec(GAZEBO)  # the upstream file parses the same
    assert (cam.width, cam.height, cam.update_rate) == (gz["width"], gz["height"],
                                                        gz["cam_rate"])
    assert (las.count, las.update_rate, las.noise_std) == (720, gz["laser_rate"],
                                                           gz["laser_noise"])
    bad = tmp_path / "bad.gazebo"
    bad.write_text("<robot><gazebo reference='x'><sensor type='camera' name='c'/></gazebo>"
                   "</robot>")
    for parse in (camera_spec, laser_spec):
        with pytest.raises(ParamsError) as err:
            parse(bad)
        assert "\n" not in str(err.value) and str(bad) in str(err.value)
    urdf = tmp_path / "no_camera.urdf"
    root = ET.parse(URDF).getroot()
    for el in list(root):
        if (el.tag == "link" and el.get("name", "").startswith("camera")) or (
                el.tag == "joint" and el.get("name", "").startswith("camera")):
            root.remove(el)
    ET.ElementTree(root).write(urdf)
    with pytest.raises(ParamsError, match="has no link 'camera_link' for the camera camera1"):
        SensorScene(urdf, camera=cam)


def test_no_camera_no_laser_no_tf_remove_them(graph):
    """--no-camera --no-laser --no-tf: no such topics, no camera node, no robot_state_publisher."""
    import xmlrpc.client

    from rrbot_lab.ros.master import free_port, master_online

    uri = f"http://127.0.0.1:{free_port()}"
    env = dict(graph["env"], ROS_MASTER_URI=uri)
    sim = Proc([sys.executable, "-m", "rrbot_lab.ros.node", "--no-camera", "--no-laser",
                "--no-tf", "--rtf", "5"], env=env, log_dir=graph["tmp"], name="bare")
    try:
        wait_until(lambda: master_online(uri, timeout=0.2) or not sim.alive(), 30, "own master")

        def state():
            return xmlrpc.client.ServerProxy(uri).getSystemState("/t")[2]

        wait_until(lambda: not sim.alive() or "/gazebo/reset_world" in
                   {s for s, _ in state()[2]}, 30, "the simulator's services")
        assert sim.alive(), sim.stderr()[-800:]
        pubs = {t: nodes for t, nodes in state()[0]}
        assert "/rrbot/joint_states" in pubs and "/rosout_agg" in pubs
        for topic in ("/tf", "/tf_static", "/rrbot/camera1/image_raw",
                      "/rrbot/camera1/camera_info", "/rrbot/laser/scan"):
            assert topic not in pubs, topic
        nodes = {n for ns in pubs.values() for n in ns}
        assert "/robot_state_publisher" not in nodes and "/gazebo/camera1" not in nodes
    finally:
        sim.stop(grace=5.0)
    assert sim.popen.returncode == 0, sim.stderr()[-800:]


def test_sensor_schedule_is_drift_free_and_restarts_after_a_reset():
    """Measurement n at the first 1 ms step with t ≥ n / rate; a reset starts over (no ROS)."""
    from rrbot_lab.ros.sensors import _Schedule

    def steps(rate, k0, k1, sched):
        return [k for k in range(k0, k1) if sched.due(k * 0.001)]

    cam = _Schedule(30.0, 0.001)
    got = steps(30.0, 0, 1001, cam)
    assert got[:4] == [34, 67, 100, 134]  # ceil(1000 n / 30)
    assert len(got) == 30 and got[-1] == 1000  # 30 per simulated second, no drift
    assert steps(30.0, 0, 101, cam) == [34, 67, 100]  # after reset_simulation (t back to 0)
    assert steps(40.0, 0, 101, _Schedule(40.0, 0.001)) == [25, 50, 75, 100]
