"""Timing of `rrbot ros`: 50 Hz joint_states of sim time, RTF 1 by default, --rtf, pause."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from ros_support import require_ros, ros, wait_until  # noqa: F401  (ros: fixture)

pytestmark = [pytest.mark.ros, pytest.mark.filterwarnings("ignore::DeprecationWarning:rospy")]


@pytest.fixture(scope="module", autouse=True)
def _ros():
    require_ros()


class Clock:
    """Collects /clock: (sim s, wall s)."""

    def __init__(self, rospy) -> None:
        from rosgraph_msgs.msg import Clock as ClockMsg

        self.lock = threading.Lock()
        self.ticks: list[tuple[float, float]] = []
        self.sub = rospy.Subscriber("/clock", ClockMsg, self._cb, queue_size=500)
        wait_until(lambda: self.sub.get_num_connections() >= 1, 10, "/clock connection")

    def _cb(self, m) -> None:
        with self.lock:
            self.ticks.append((m.clock.to_sec(), time.perf_counter()))

    def since(self, wall: float) -> list[tuple[float, float]]:
        with self.lock:
            return [t for t in self.ticks if t[1] >= wall]


@pytest.fixture(scope="module")
def sim_rt(ros):  # noqa: F811
    proc = ros.start_sim()  # defaults: RTF 1, 50 Hz, as Gazebo + the course's yaml
    yield proc
    ros.stop_sim()


def test_joint_states_at_50_hz_of_sim_time_and_real_time_by_default(ros, sim_rt):  # noqa: F811
    states = ros.states()
    try:
        time.sleep(2.5)
    finally:
        states.close()
    msgs = states.snapshot()[5:]  # skip the connection's first messages
    stamps = np.array([m[0] for m in msgs])
    wall = np.array([m[4] for m in msgs])
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert rate == pytest.approx(50.0, abs=1.0)
    # every sim second holds exactly 50 samples, 20 ms apart
    assert np.diff(stamps) == pytest.approx(0.02, abs=1e-6)
    whole = stamps[(stamps >= np.ceil(stamps[0])) & (stamps < np.ceil(stamps[0]) + 1)]
    assert len(whole) == 50
    # real-time factor 1 (wall time between first and last message)
    rtf = (stamps[-1] - stamps[0]) / (wall[-1] - wall[0])
    assert rtf == pytest.approx(1.0, abs=0.05)
    jitter = np.diff(wall).std()
    assert jitter < 0.005, f"joint_states wall-clock jitter {jitter * 1e3:.2f} ms"


def test_pause_stops_and_unpause_resumes_sim_time(ros, sim_rt):  # noqa: F811
    clock = Clock(ros.rospy)
    states = ros.states()
    try:
        ros.call("pause_physics")
        time.sleep(0.1)  # messages already on the wire
        w0 = time.perf_counter()
        n_states = len(states.snapshot())
        time.sleep(0.6)
        paused = clock.since(w0)
        assert paused, "no /clock while paused (late joiners need it)"
        assert len({t for t, _ in paused}) == 1  # sim time stands still
        assert len(states.snapshot()) == n_states  # no joint_states while paused
        t_paused = paused[-1][0]
        ros.call("unpause_physics")
        w1 = time.perf_counter()
        time.sleep(0.6)
        running = clock.since(w1)
        advance = running[-1][0] - t_paused
        assert advance == pytest.approx(running[-1][1] - w1, abs=0.1)  # RTF 1 again
        assert len(states.snapshot()) > n_states + 20
    finally:
        clock.sub.unregister()
        states.close()


SIM_TIME_CLIENT = """
import sys, time, rospy
rospy.init_node("sim_time_client", anonymous=True)
while rospy.get_rostime().to_sec() == 0:
    time.sleep(0.01)
r = rospy.Rate(10)  # Hz of sim time
t0, w0 = rospy.get_time(), time.time()
for _ in range(20):
    r.sleep()
print(rospy.get_time() - t0, time.time() - w0)
"""


def test_rtf_runs_faster_and_sim_time_clients_follow(ros, tmp_path):  # noqa: F811
    ros.start_sim("--rtf", "4")
    try:
        clock = Clock(ros.rospy)
        time.sleep(1.0)
        ticks = clock.since(time.perf_counter() - 0.8)
        clock.sub.unregister()
        (s0, w0), (s1, w1) = ticks[0], ticks[-1]
        assert (s1 - s0) / (w1 - w0) == pytest.approx(4.0, rel=0.1)
        # a student's script using rospy.Rate on sim time: 2 s of sim time in ~0.5 s of wall
        script = tmp_path / "sim_time_client.py"
        script.write_text(SIM_TIME_CLIENT)
        client = ros.system_python(script, name="simtime")
        assert client.wait(timeout=30) == 0, client.stderr()
        sim_s, wall_s = map(float, client.stdout().split())
        assert sim_s == pytest.approx(2.0, abs=0.1)
        assert wall_s == pytest.approx(0.5, abs=0.2)
    finally:
        ros.stop_sim()
