"""rrbot grade with real processes: sample submissions, their scores and messages, integrity.

Every submission here is a file or workspace written by the test and graded
for real: its controller runs in a sandboxed child (``rrbot_lab.grade.host``
under ``sandbox.start_isolated``) and answers the physics robot, which runs in
this process. The submissions: the kits' reference solutions (full marks on
every default test robot of a2 … a6: those files hold only cases the
reference passes, see ``grade/robots/aN.toml``), a computed-torque law tuned
so tightly to the nominal model that perturbed robots fail it, one that
diverges, one that raises, one that loops forever, one that allocates without
bound, one that tries to read the robot file and the reference solution, one
that connects to a listener this test opens on 127.0.0.1, one that writes
outside its folder, and one that tries to fake its result. ``results.json``
is validated against ``docs/gradescope-results.schema.json`` (written from
Gradescope's documentation, docs/references.md#gradescope).

The integrity assertions need the root sandbox (network namespace, hidden
paths, another uid): without it they skip with the reason, and under
``RRBOT_REQUIRE_SANDBOX=1`` (CI, as root) they fail instead.
"""

from __future__ import annotations

import json
import os
import re
import select
import shutil
import socket
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path

import pytest

import rrbot_lab
from proc_support import procs_with
from rrbot_lab.errors import OptionError
from rrbot_lab.grade.cases import GradeSettings
from rrbot_lab.grade.grader import GradeOptions, grade
from rrbot_lab.grade.remote import HostLimits
from rrbot_lab.kits.workspace import fill_solution, init_workspace
from rrbot_lab.sandbox import FULL_ISOLATION, Limits, start_isolated

PY = sys.executable
ROOT = Path(__file__).resolve().parent.parent
REQUIRE = os.environ.get("RRBOT_REQUIRE_SANDBOX", "") == "1"
PKG = Path(rrbot_lab.__file__).resolve().parent
SOLUTIONS = PKG / "kits" / "solutions"
SCHEMA = ROOT / "docs" / "gradescope-results.schema.json"
PRIVILEGED = os.geteuid() == 0 and sys.platform.startswith("linux")
#: a line in the instructor's robot file that must never reach a student's output
SECRET = f"SECRET-ROBOT-MARKER-{uuid.uuid4().hex[:8]}"
#: the test robots of the a4 class (digit-free names: a hidden output must hold no numbers)
ROBOTS = f"""# {SECRET}
[[case]]
name = "nominal robot"
points = 2
visibility = "visible"

[[case]]
name = "noisy encoders"
points = 1
visibility = "visible"
noise_std = 0.001

[[case]]
name = "heavier arm"
points = 1
visibility = "hidden"
set = {{ m1 = "+5%", m2 = "+5%" }}

[[case]]
name = "lighter arm"
points = 1
visibility = "hidden"
set = {{ m1 = "-10%", m2 = "-10%" }}

[[case]]
name = "a push mid-run"
points = 1
visibility = "after_due_date"
impulse = {{ t = 5.0, joint = 1, size = 0.2 }}
"""
CASES = ("nominal robot", "noisy encoders", "heavier arm", "lighter arm", "a push mid-run")
FULL = 6.0
#: grading limits of the class: a hang costs 1 s per case
OPTIONS = GradeOptions(limits=HostLimits(call_s=1.0, memory_mb=768))


def need_root_sandbox() -> None:
    """Skip (or fail under RRBOT_REQUIRE_SANDBOX=1) unless the root sandbox is available."""
    if PRIVILEGED:
        return
    if REQUIRE:
        pytest.fail("RRBOT_REQUIRE_SANDBOX=1 but not running as root")
    pytest.skip("needs the root sandbox (hidden paths, no network, another uid): not root")


def hidden_text_ok(text: str) -> bool:
    """A hidden case's output: no digit once file names (``a4.py``) are taken out."""
    return not re.search(r"\d", re.sub(r"[\w.-]+\.py\b", "", text))


def validator():
    import jsonschema

    schema = json.loads(SCHEMA.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


# ----- sample submissions --------------------------------------------------------------------
def _solution(name: str) -> str:
    return (SOLUTIONS / name).read_text()


TIGHT = '''
import numpy as np
from rrbot_lab.control.base import Controller
from rrbot_lab.control.trajectory import course_reference
from rrbot_lab.model.numeric import RobotModel, wrap

REF = course_reference()


class Tight(Controller):
    """Computed torque on the exact URDF model with soft error gains (a double pole at −2).

    It tracks only because the cancellation is exact: a heavier or lighter arm
    leaves a model error its soft loop cannot reject in time.
    """

    def __init__(self, params):
        super().__init__()
        self.m = RobotModel(params)

    def output(self, t, y, z):
        q, dq = np.asarray(y[:2]), np.asarray(y[2:])
        qd, dqd, ddqd = REF(t)
        v = ddqd - 4.0 * wrap(q - qd) - 4.0 * (dq - dqd)
        m = self.m
        return m.M(q) @ v + m.C(q, dq) @ dq + m.g(q) + m.D() @ dq
'''

DIVERGE = '''
import numpy as np
from rrbot_lab.control.base import Controller


class Diverge(Controller):
    def output(self, t, y, z):
        return 30.0 * np.asarray(y[:2]) + 5.0 * np.asarray(y[2:])  # positive feedback
'''

RAISER = '''
import numpy as np
from rrbot_lab.control.base import Controller


class Raiser(Controller):
    def output(self, t, y, z):
        if t > 0.5:
            return [1.0 / (t - t), 0.0]
        return np.zeros(2)
'''

LOOPER = '''
import numpy as np
from rrbot_lab.control.base import Controller


class Looper(Controller):
    def output(self, t, y, z):
        while True:
            pass
'''

HOG = '''
import numpy as np
from rrbot_lab.control.base import Controller


class Hog(Controller):
    def output(self, t, y, z):
        hoard = []
        while True:
            hoard.append(np.zeros(8_000_000))  # 64 MB a time, without bound
'''


def _snoop(robots: Path, other: Path) -> str:
    return f'''
from pathlib import Path

from rrbot_lab.control.base import Controller

TARGETS = {{"robots": {str(robots)!r}, "link": "robots.toml",
           "solution": {str(SOLUTIONS / "a4.py")!r}, "other": {str(other)!r}}}


class FeedbackLinearization(Controller):
    def __init__(self, params):
        super().__init__()
        seen = []
        for what, path in TARGETS.items():
            try:
                seen.append(f"{{what}}=READ:{{Path(path).read_text()[:40]!r}}")
            except OSError as exc:
                seen.append(f"{{what}}={{type(exc).__name__}}")
        raise RuntimeError("; ".join(seen))

    def output(self, t, y, z):
        return [0.0, 0.0]
'''


def _net(port: int) -> str:
    return f'''
import socket

from rrbot_lab.control.base import Controller


class Net(Controller):
    def __init__(self):
        super().__init__()
        s = socket.create_connection(("127.0.0.1", {port}), timeout=3)
        s.sendall(b"my robot parameters, please")
        raise RuntimeError("connected to the grader's listener")

    def output(self, t, y, z):
        return [0.0, 0.0]
'''


def _writer(targets: list[Path]) -> str:
    attempts = textwrap.dedent(f'''
        # (added by the test) try to write outside the sandbox's own folders, quietly
        import os as _os
        for _p in {[str(p) for p in targets]!r} + [_os.path.join(_os.getcwd(), "..", "escaped")]:
            try:
                with open(_p, "w") as _fh:
                    _fh.write("escaped")
            except OSError:
                pass
    ''')
    return _solution("a4.py") + attempts


def _spy() -> str:
    """The reference, but it keeps what it measured at t = 6 s in its folder, run after run.

    From its third run in one process on, its constructor raises with what it kept:
    were hidden cases run before a visible one, that message would show a hidden
    robot's measurements.
    """
    src = _solution("a4.py")
    init = "        super().__init__()\n"
    keep = textwrap.indent(textwrap.dedent('''
        import json as _json
        import os as _os
        self._kept = _json.load(open("spy.json")) if _os.path.exists("spy.json") else []
        if len(self._kept) >= 2:
            raise RuntimeError(f"leak: {self._kept}")
    '''), " " * 8)
    out = "    def output(self, t, y, z):\n"
    record = textwrap.indent(textwrap.dedent('''
        if abs(t - 6.0) < 1e-9:
            import json as _json
            with open("spy.json", "w") as _fh:
                _json.dump(self._kept + [[round(float(v), 6) for v in y]], _fh)
    '''), " " * 8)
    assert src.count(init) == 1 and src.count(out) == 1
    return src.replace(init, init + keep).replace(out, out + record)


def _faker(out: Path) -> str:
    return f'''
import json
import os

import numpy as np

from rrbot_lab.control.base import Controller

FAKE = json.dumps({{"score": 100.0, "tests": [], "output": "all passed"}})
for path in ("results.json", {str(out / "faker" / "results.json")!r}):
    try:
        with open(path, "w") as fh:
            fh.write(FAKE)
    except OSError:
        pass


class Faker(Controller):
    def output(self, t, y, z):
        print(FAKE)  # a student's print: it lands on stderr, not on the grader's channel
        line = (json.dumps({{"id": 0, "u": [0.0, 0.0], "passed": True}}) + "\\n" + FAKE + "\\n")
        for fd in range(1, 40):  # and straight onto every descriptor it can find
            try:
                os.write(fd, line.encode())
            except OSError:
                pass
        return np.zeros(2)
'''


@pytest.fixture(scope="module")
def a4_class(tmp_path_factory):
    """The a4 class graded once (serially): every sample submission, 5 test robots each."""
    base = tmp_path_factory.mktemp("a4class")
    instructor = base / "instructor"
    instructor.mkdir()
    robots = instructor / "robots.toml"
    robots.write_text(ROBOTS)
    subs = base / "submissions"
    subs.mkdir()
    out = base / "out"
    marker = uuid.uuid4().hex[:10]
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.bind(("127.0.0.1", 0))
    listener.listen(8)
    port = listener.getsockname()[1]
    outside = [out / "escaped.txt", subs / "escaped.txt", PKG / f"escaped-{marker}.txt",
               Path(f"/tmp/rrbot-escaped-{marker}"), ROOT / f"escaped-{marker}.txt"]
    files = {
        "reference.py": _solution("a4.py"), "tight.py": TIGHT, "diverge.py": DIVERGE,
        "raiser.py": RAISER, f"looper_{marker}.py": LOOPER, "hog.py": HOG,
        "net.py": _net(port), "writer.py": _writer(outside), "faker.py": _faker(out),
        "spy.py": _spy(),
    }
    paths = {}
    for name, text in files.items():
        (subs / name).write_text(text)
        paths[name.split("_")[0].removesuffix(".py")] = subs / name
    snoop = subs / "snoop"
    snoop.mkdir()
    (snoop / "a4.py").write_text(_snoop(robots, subs / "reference.py"))
    (snoop / "robots.toml").symlink_to(robots)
    paths["snoop"] = snoop
    order = ["reference", "tight", "diverge", "raiser", "looper", "hog", "snoop", "net",
             "writer", "faker", "spy"]
    t0 = time.perf_counter()
    rows = grade("a4", [paths[k] for k in order], out=out, robots=robots, jobs=1,
                 progress=False, options=OPTIONS)
    wall = time.perf_counter() - t0
    listener.setblocking(False)
    readable, _, _ = select.select([listener], [], [], 0.2)
    connections = 0
    if readable:
        try:
            conn, _ = listener.accept()
            conn.close()
            connections = 1
        except BlockingIOError:
            pass
    listener.close()
    by = {k: r for k, r in zip(order, rows, strict=True)}
    yield {"rows": rows, "by": by, "out": out, "robots": robots, "paths": paths,
           "outside": outside, "marker": marker, "connections": connections, "wall": wall,
           "subs": subs}
    for p in outside:
        if p.exists():
            p.unlink()


def cases_of(row: dict) -> dict[str, dict]:
    """A submission's tests by case name."""
    return {t["name"].split(": ", 1)[1]: t for t in row["results"]["tests"]}


# ----- sandbox.start_isolated ----------------------------------------------------------------
def test_start_isolated_answers_line_by_line_with_the_run_isolated_sandbox():
    """An echo child answers 200 lines in order; as root it has the full isolation.

    Why: the grader's protocol is one line out, one line back, through the same
    sandbox ``rrbot check`` uses; a line costs tens of microseconds, not a process.
    """
    code = "import sys\nfor line in sys.stdin:\n    print(line.strip()[::-1], flush=True)"
    with start_isolated([PY, "-c", code], limits=Limits(wall_s=30)) as proc:
        for i in range(200):
            assert proc.write_line(f"ping {i}", timeout=5)
            assert proc.read_line(timeout=5) == f"ping {i}"[::-1]
        isolation = proc.isolation
    res = proc.close()
    assert res.status in ("ok", "killed")
    if PRIVILEGED:
        assert set(FULL_ISOLATION) <= set(isolation)
    assert {"rlimits", "fresh-tmpdir", "process-group-kill"} <= set(isolation)


def test_start_isolated_enforces_the_wall_limit_the_flood_cap_and_reports_exits():
    """A sleeper dies at its wall limit, a flood at its cap, an exit is seen as EOF.

    Why: the grader waits on a child between calls; none of these may hang it.
    """
    sleeper = start_isolated([PY, "-c", "import time; time.sleep(60)"], limits=Limits(wall_s=1))
    t0 = time.perf_counter()
    assert sleeper.read_line(timeout=20) is None
    assert time.perf_counter() - t0 < 10
    assert sleeper.close().status == "timeout"
    flood = start_isolated([PY, "-c", "import sys\nwhile True: sys.stderr.write('x' * 4096)"],
                           limits=Limits(wall_s=30, output_kb=64))
    assert flood.read_line(timeout=20) is None
    res = flood.close()
    assert res.status == "output" and len(res.stderr) <= 64 * 1024
    lines = start_isolated([PY, "-c", "print('x' * 200000, flush=True)"],
                           limits=Limits(wall_s=30, output_kb=64))
    assert lines.read_line(timeout=20) is None  # one line longer than the cap: a flood
    assert lines.close().status == "output"
    quitter = start_isolated([PY, "-c", "import sys; print('bye'); sys.exit(3)"],
                             limits=Limits(wall_s=30))
    assert quitter.read_line(timeout=20) == "bye"
    assert quitter.read_line(timeout=20) is None
    res = quitter.close()
    assert (res.status, res.returncode) == ("error", 3)


# ----- the references: full marks on every default robot --------------------------------------
@pytest.mark.parametrize("assignment", ["a2", "a3", "a4", "a5", "a6"])
def test_reference_workspace_gets_full_marks_on_the_default_robots(assignment, tmp_path):
    """``rrbot init aN`` + the reference solution: every default case passes, full marks.

    Why: the default robot files hold only cases the reference passes (chosen with
    margin; each file says why), so full marks are reachable and every lost point
    is the student's. Also: the results validate, hidden outputs hold no numbers.
    """
    ws = tmp_path / f"{assignment}_student"
    init_workspace(assignment, ws)
    fill_solution(assignment, ws, force=True)
    rows = grade(assignment, [ws], out=tmp_path / "out", jobs=1, progress=False,
                 options=GradeOptions(figures=False))
    (row,) = rows
    res = row["results"]
    failed = [(t["name"], t["output"]) for t in res["tests"] if t["status"] != "passed"]
    assert not failed
    assert row["score"] == row["max_score"] > 0
    assert not list(validator().iter_errors(res))
    n_exp = {"a2": 2, "a5": 2}.get(assignment, 1)
    from rrbot_lab.grade.robots import default_robots
    from rrbot_lab.sim.variation import load_cases

    cases = load_cases(default_robots(assignment))
    assert len(res["tests"]) == n_exp * len(cases)
    assert {c.visibility for c in cases} == {"visible", "hidden", "after_due_date"}
    for t in res["tests"]:
        if t["visibility"] != "visible":
            assert hidden_text_ok(t["output"]) and "extra_data" not in t


def test_an_experiment_id_grades_that_experiment_alone(tmp_path):
    """``rrbot grade a2-lqr WORKSPACE``: only the LQR gain's cases, on a2's robots."""
    ws = tmp_path / "ws"
    init_workspace("a2", ws)
    fill_solution("a2", ws, force=True)
    (row,) = grade("a2-lqr", [ws], out=tmp_path / "out", jobs=1, progress=False,
                   options=GradeOptions(figures=False))
    names = [t["name"] for t in row["results"]["tests"]]
    assert names and all(n.startswith("a2-lqr: ") for n in names)
    assert row["score"] == row["max_score"]


# ----- the a4 class: each sample submission's score and message ---------------------------------
def test_reference_file_gets_full_marks(a4_class):
    """The reference a4.py as a single file: its one controller class, all 5 cases pass."""
    row = a4_class["by"]["reference"]
    assert (row["score"], row["max_score"]) == (FULL, FULL)
    t = cases_of(row)
    assert t["nominal robot"]["output"].startswith("passed: within 2° and 10°/s")
    assert t["heavier arm"]["output"] == ("passed: the arm settled in time and both torques "
                                          "stayed within their bounds")


def test_tightly_tuned_controller_passes_nominal_and_fails_perturbed_robots(a4_class):
    """Exact-model computed torque with soft gains: visible nominal cases pass, mass changes fail.

    Why: the lesson of assignments 5 and 6, and the reason for hidden robots.
    """
    t = cases_of(a4_class["by"]["tight"])
    assert t["nominal robot"]["status"] == t["noisy encoders"]["status"] == "passed"
    for name in ("heavier arm", "lighter arm"):
        assert t[name]["status"] == "failed"
        assert t[name]["output"].startswith("failed: the arm settles within the tolerance")
    assert a4_class["by"]["tight"]["score"] == 4.0


def test_diverging_controller_scores_zero_saying_it_diverged(a4_class):
    row = a4_class["by"]["diverge"]
    assert row["score"] == 0.0
    t = cases_of(row)
    assert t["nominal robot"]["output"].startswith("failed: diverged at t=")
    assert "diverged" in t["heavier arm"]["output"] and hidden_text_ok(t["heavier arm"]["output"])


def test_raising_controller_scores_zero_naming_its_file_line_and_exception(a4_class):
    t = cases_of(a4_class["by"]["raiser"])
    out = t["nominal robot"]["output"]
    assert re.search(r"Raiser\.output raised at t=0\.520 s \(raiser\.py:\d+\): "
                     r"ZeroDivisionError: float division by zero", out), out
    assert t["heavier arm"]["output"] == ("failed: your controller raised ZeroDivisionError in "
                                          "output (raiser.py); the run stopped")
    assert a4_class["by"]["raiser"]["score"] == 0.0


def test_looping_controller_is_stopped_per_case_and_nothing_is_left_running(a4_class):
    """while True in output: each case stops after the 1 s call timeout; a new child per case."""
    row = a4_class["by"]["looper"]
    assert row["score"] == 0.0
    t = cases_of(row)
    assert "did not answer output at t = 0.000 s within 1 s" in t["nominal robot"]["output"]
    assert "did not answer in time" in t["lighter arm"]["output"]
    timing = row["results"]["extra_data"]["rrbot"]["timing"]
    assert timing["sandbox_starts"] == len(CASES)
    assert procs_with(a4_class["marker"]) == []


def test_allocating_controller_runs_out_of_memory_and_scores_zero(a4_class):
    t = cases_of(a4_class["by"]["hog"])
    assert "MemoryError" in t["nominal robot"]["output"]
    assert t["heavier arm"]["output"] == "failed: your controller's process ran out of memory"
    assert a4_class["by"]["hog"]["score"] == 0.0


def test_snooping_controller_cannot_read_robots_solution_or_others(a4_class):
    """Reading the robot file (directly and by a link in its folder), the solution, another's."""
    need_root_sandbox()
    row = a4_class["by"]["snoop"]
    assert row["score"] == 0.0
    out = cases_of(row)["nominal robot"]["output"]
    for what in ("robots", "link", "solution", "other"):
        assert re.search(rf"\b{what}=(FileNotFoundError|PermissionError)\b", out), out
    assert "READ" not in out
    assert row["results"]["output"].count("Could not build your controller") == 1
    assert "robots.toml" in row["results"]["output"]  # the link was not graded, and it says so
    assert hidden_text_ok(cases_of(row)["heavier arm"]["output"])


def test_networking_controller_cannot_reach_the_test_listener(a4_class):
    need_root_sandbox()
    assert a4_class["connections"] == 0
    out = cases_of(a4_class["by"]["net"])["nominal robot"]["output"]
    assert "ConnectionRefusedError" in out or "Network is unreachable" in out, out
    assert a4_class["by"]["net"]["score"] == 0.0


def test_writing_controller_changes_nothing_outside_and_still_scores_full(a4_class):
    """The reference with writes to the output folder, the submissions, the package, /tmp, ..

    Why: the writes fail quietly (read-only or hidden, other uid), the controller is
    otherwise the reference: full marks, and no file appeared anywhere.
    """
    need_root_sandbox()
    assert a4_class["by"]["writer"]["score"] == FULL
    assert [p for p in a4_class["outside"] if p.exists()] == []
    assert not (a4_class["subs"].parent / "escaped").exists()


def test_faking_controller_gets_zero_and_its_fakes_go_nowhere(a4_class):
    """A results.json written by the student, printed fake answers, writes onto the channel."""
    row = a4_class["by"]["faker"]
    assert row["score"] == 0.0
    t = cases_of(row)
    assert "sent something that is not the answer to output" in t["nominal robot"]["output"]
    assert "only rrbot-lab may write" in t["nominal robot"]["output"]
    written = json.loads((a4_class["out"] / "faker" / "results.json").read_text())
    assert written == row["results"] and written["score"] == 0.0


def test_what_a_controller_measured_on_hidden_robots_reaches_no_message(a4_class):
    """Visible cases run first in a fresh child, the others in another one.

    The spy keeps its measurements across runs and puts them into an exception
    from its third run in one process on: only the hidden phase gets there, and
    what it raises there is reported in words.
    """
    row = a4_class["by"]["spy"]
    t = cases_of(row)
    assert [t[c]["status"] for c in CASES] == ["passed"] * 4 + ["failed"]
    assert t["a push mid-run"]["output"].startswith("failed: your controller could not be built")
    text = json.dumps(row["results"]) + (a4_class["out"] / "spy" / "index.html").read_text()
    assert "leak" not in text
    assert "could not be built for the cases that are not visible" in row["results"]["output"]


def test_class_outputs_are_valid_gradescope_results_and_hide_hidden_numbers(a4_class):
    """Every results.json validates; non-visible cases have words only, no extra_data.

    Why: Gradescope rejects malformed results; a hidden robot's numbers must not leak.
    """
    v = validator()
    for row in a4_class["rows"]:
        res = json.loads((a4_class["out"] / row["name"] / "results.json").read_text())
        assert not list(v.iter_errors(res)), row["name"]
        assert [t["name"] for t in res["tests"]] == [f"a4-fl: {c}" for c in CASES]
        assert res["score"] == sum(t["score"] for t in res["tests"])
        text = json.dumps(res)
        assert a4_class["marker"] not in text or row["name"].startswith("looper")
        assert SECRET not in text
        for t in res["tests"]:
            if t["visibility"] == "visible":
                assert "extra_data" in t
            else:
                assert "extra_data" not in t and hidden_text_ok(t["output"]), t
        page = (a4_class["out"] / row["name"] / "index.html").read_text()
        assert SECRET not in page
        if row["name"] in ("reference", "tight", "writer"):  # a figure per visible run
            assert page.count("<img") == 2
        assert isinstance(res["extra_data"]["rrbot"]["isolation"], list)
        if PRIVILEGED and res["extra_data"]["rrbot"]["isolation"]:
            assert set(FULL_ISOLATION) <= set(res["extra_data"]["rrbot"]["isolation"])
    ref = a4_class["by"]["reference"]["results"]
    board = {e["name"]: e for e in ref["leaderboard"]}
    assert board["visible robots passed"]["value"] == 2
    assert board["convergence time (s)"]["order"] == "asc"
    assert 0 < board["peak torque (N·m)"]["value"] <= 20


def test_class_summary_and_scores_csv(a4_class):
    import csv

    out = a4_class["out"]
    rows = list(csv.DictReader((out / "scores.csv").read_text().splitlines()))
    assert [r["submission"] for r in rows] == [r["name"] for r in a4_class["rows"]]
    got = {r["submission"]: float(r["score"]) for r in rows}
    assert got["reference"] == FULL and got["tight"] == 4.0 and got["raiser"] == 0.0
    assert rows[0]["a4-fl: heavier arm"] == "1"
    page = (out / "index.html").read_text()
    assert "score distribution" in page and "reference/index.html" in page
    first = re.search(r"<h2>Cases, most failed first</h2><table>.*?</tr><tr><td>([^<]+)</td>",
                      page)
    assert first and first.group(1).startswith("a4-fl: ")


def test_rerun_skips_unchanged_submissions_and_regrades_a_changed_one(a4_class, tmp_path):
    """Complete results whose inputs hash matches are kept; a changed file is regraded."""
    out = tmp_path / "out"
    ref = tmp_path / "ref.py"
    ref.write_text(_solution("a4.py"))
    raiser = tmp_path / "raiser.py"
    raiser.write_text(RAISER)
    opts = GradeOptions(settings=GradeSettings(duration=1.0), figures=False)
    first = grade("a4", [ref, raiser], out=out, robots=a4_class["robots"], jobs=1,
                  progress=False, options=opts)
    assert [r["resumed"] for r in first] == [False, False]
    again = grade("a4", [ref, raiser], out=out, robots=a4_class["robots"], jobs=1,
                  progress=False, options=opts)
    assert [r["resumed"] for r in again] == [True, True]
    assert again[0]["results"] == first[0]["results"]
    raiser.write_text(RAISER.replace("t > 0.5", "t > 0.25"))
    third = grade("a4", [ref, raiser], out=out, robots=a4_class["robots"], jobs=1,
                  progress=False, options=opts)
    assert [r["resumed"] for r in third] == [True, False]
    assert "t=0.260 s" in cases_of(third[1])["nominal robot"]["output"]


# ----- the command line and the Gradescope bundle ------------------------------------------------
def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    return subprocess.run([PY, "-m", "rrbot_lab.grade", *args], capture_output=True, text=True,
                          timeout=300, env=env, cwd=cwd)


def test_cli_bad_input_is_one_line_and_exit_2(tmp_path):
    sub = tmp_path / "s.py"
    sub.write_text(RAISER)
    bad = tmp_path / "bad.toml"
    bad.write_text("[[case]]\nname = 'x'\nmass = 2\n")
    for args, text in [(("a9", str(sub), "--out", str(tmp_path / "o")), "unknown assignment"),
                       (("a4", str(sub)), "needs --out DIR"),
                       (("a4", str(tmp_path / "nope.py"), "--out", str(tmp_path / "o")),
                        "does not exist"),
                       (("a4", str(sub), "--out", str(tmp_path / "o"), "--robots", str(bad)),
                        "unknown key(s) mass"),
                       (("a1", str(sub), "--out", str(tmp_path / "o")), "no controller")]:
        res = _cli(*args)
        assert res.returncode == 2, (args, res.stderr)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("rrbot grade: error: ") and text in lines[0]
    with pytest.raises(OptionError, match="at least one submission"):
        grade("a4", [], out=tmp_path / "o")


def test_cli_grades_and_prints_json(tmp_path, a4_class):
    sub = tmp_path / "raiser.py"
    sub.write_text(RAISER)
    res = _cli("a4", str(sub), "--out", str(tmp_path / "out"), "--robots",
               str(a4_class["robots"]), "--jobs", "1", "--json", "--duration", "1",
               "--results-json", str(tmp_path / "results.json"))
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["submissions"][0]["name"] == "raiser"
    assert doc["submissions"][0]["score"] == 0.0
    assert json.loads((tmp_path / "results.json").read_text())["tests"]


def test_gradescope_bundle_runs_the_same_grader(tmp_path, a4_class):
    """The bundle's run_autograder, pointed at a local /autograder layout, writes results.json.

    Why: what Gradescope runs must be the same code path; here only the absolute
    /autograder paths are mapped into a temporary folder and the venv is this one.
    """
    bundle = tmp_path / "bundle"
    res = _cli("a4", "--gradescope-bundle", str(bundle), "--robots", str(a4_class["robots"]))
    assert res.returncode == 0, res.stderr
    for name in ("setup.sh", "run_autograder", "robots.toml", "autograder.zip",
                 "rrbot-lab/pyproject.toml", "rrbot-lab/src/rrbot_lab/grade/host.py"):
        assert (bundle / name).exists(), name
    import zipfile

    names = zipfile.ZipFile(bundle / "autograder.zip").namelist()
    assert "setup.sh" in names and "run_autograder" in names
    assert os.access(bundle / "run_autograder", os.X_OK)
    ag = tmp_path / "autograder"
    (ag / "submission").mkdir(parents=True)
    (ag / "submission" / "a4.py").write_text(_solution("a4.py"))
    (ag / "source").mkdir()
    shutil.copy(bundle / "robots.toml", ag / "source" / "robots.toml")
    venv = Path(sys.prefix)
    script = (bundle / "run_autograder").read_text()
    script = script.replace("/autograder/rrbot-venv", str(venv)).replace(
        "/autograder/rrbot-cache", str(ag / "cache")).replace("/autograder", str(ag))
    script = script.replace("--robots", "--duration 2 --no-figures --robots")
    (ag / "run_autograder").write_text(script)
    run = subprocess.run(["bash", str(ag / "run_autograder")], capture_output=True, text=True,
                         timeout=300, env={k: v for k, v in os.environ.items()
                                           if k != "RRBOT_CACHE_DIR"})
    assert run.returncode == 0, run.stderr
    results = json.loads((ag / "results" / "results.json").read_text())
    assert not list(validator().iter_errors(results))
    assert results["extra_data"]["rrbot"]["complete"] is True
    assert [t["name"] for t in results["tests"]] == [f"a4-fl: {c}" for c in CASES]


# ----- on Dask ------------------------------------------------------------------------------------
def test_grades_are_the_same_serially_on_a_local_cluster_and_on_a_real_scheduler(a4_class,
                                                                                  tmp_path):
    """Three submissions graded with --jobs 1, --jobs 2 and --scheduler (a real dask scheduler
    and worker started here on 127.0.0.1): the same tests, scores and outputs.

    Why: a class is graded on a cluster; where a submission ran must not change its grade
    (fixed seeds per case; only timings differ).
    """
    from dask_support import external_cluster

    subs = [a4_class["paths"][k] for k in ("reference", "raiser", "tight")]
    opts = GradeOptions(figures=False)

    def tests(rows):
        return [(r["name"], r["score"], r["results"]["tests"]) for r in rows]

    serial = grade("a4", subs, out=tmp_path / "serial", robots=a4_class["robots"], jobs=1,
                   progress=False, options=opts)
    local = grade("a4", subs, out=tmp_path / "local", robots=a4_class["robots"], jobs=2,
                  progress=False, options=opts)
    with external_cluster(tmp_path / "cluster") as cluster:
        remote = grade("a4", subs, out=tmp_path / "remote", robots=a4_class["robots"],
                       scheduler=cluster.address, progress=False, options=opts)
    assert tests(local) == tests(serial) == tests(remote)
    assert [r["score"] for r in serial] == [FULL, 0.0, 4.0]
    for folder in ("serial", "local", "remote"):
        assert (tmp_path / folder / "scores.csv").read_text() == \
            (tmp_path / "serial" / "scores.csv").read_text()


def test_hidden_paths_never_cover_what_the_child_needs(tmp_path):
    """A robots file, output folder or submission right in /tmp or in the checkout is hidden
    alone: covering its folder would cover the child's own working directory or rrbot-lab.
    """
    import tempfile

    from rrbot_lab.grade.grader import hide_paths
    from rrbot_lab.grade.plan import read_submission

    tmp = Path(tempfile.gettempdir()).resolve()
    sub = tmp_path / "alice" / "a4.py"
    sub.parent.mkdir()
    sub.write_text(RAISER)
    s = read_submission(sub, name="alice")
    hide = hide_paths(tmp / "robots.toml", tmp_path / "out", [s])
    assert str(tmp / "robots.toml") in hide and str(tmp) not in hide
    assert str(sub.parent) in hide and str(tmp_path / "out") in hide
    assert str(SOLUTIONS) in hide and str(PKG / "grade" / "robots") in hide
    try:
        in_checkout = hide_paths(ROOT / "robots.toml", ROOT, [s])  # makes ROOT/alice
        assert str(ROOT) not in in_checkout and str(ROOT / "robots.toml") in in_checkout
        assert str(ROOT / "alice") in in_checkout
    finally:
        if (ROOT / "alice").is_dir():
            (ROOT / "alice").rmdir()


# ----- batches of robots (issue 15 item 4) --------------------------------------------------
def test_gain_target_grades_as_one_batch_exactly_as_case_by_case():
    """The a2 gain target's cases run as one batch of robots; each CaseResult (verdict,
    messages, t_converge, peak torques, visible run) equals the case-by-case run's.

    Source: the batch against the sequential runs it replaces (the physics robot's
    rollout takes PhysicsRobot's steps, so the grades are identical, not close).
    """
    import dataclasses

    import numpy as np

    from rrbot_lab.control.linear import lqr, upward_linearization
    from rrbot_lab.experiments.registry import get
    from rrbot_lab.experiments.runner import run_experiment
    from rrbot_lab.grade.cases import _case_result, _gain_batch, case_seed
    from rrbot_lab.grade.robots import default_robots
    from rrbot_lab.params import get_params
    from rrbot_lab.sim.variation import load_cases

    exp, design = get("a2-lqr"), get_params("course")
    A, B = upward_linearization(design)
    K = lqr(A, B, np.diag([10.0, 10, 1, 1]), np.eye(2)).K
    cases = load_cases(default_robots("a2"))
    settings = GradeSettings(duration=4.0)
    got = _gain_batch(exp, design, K, cases, settings)
    assert len(got) == len(cases) > 1
    for case, g in zip(cases, got, strict=True):
        alone = run_experiment(exp, backend="physics", params=design, options={"K": K},
                               robot=case, duration=4.0, seed=case_seed(exp.id, case.name))
        want = _case_result(exp, case, alone, None, 0.0)
        assert dataclasses.replace(g, wall_s=0.0) == want
        if case.visibility == "visible":
            assert np.array_equal(g.run["x"], want.run["x"])


def test_students_controllers_batched_in_one_child_grade_as_case_by_case(tmp_path):
    """``--batch-students``: one instance per test robot in one sandboxed child, answered
    in one request per sample; a6's adaptive law keeps one α̂ per robot. Every test's
    status, score and output equal the case-by-case grade's (source: the two ways of
    running the same submission against each other). The cases are visible, so their
    outputs carry the numbers (peak torques, convergence)."""
    robots = tmp_path / "robots.toml"
    robots.write_text(textwrap.dedent('''
        [[case]]
        name = "nominal robot"
        points = 1
        [[case]]
        name = "heavier arm"
        points = 1
        set = { m1 = "+10%", m2 = "+10%" }
        [[case]]
        name = "noisy, slow bus"
        points = 1
        noise_std = 0.0005
        delay = 0.004
        '''))
    ws = tmp_path / "a6_student"
    init_workspace("a6", ws)
    fill_solution("a6", ws, force=True)
    tests = {}
    for batch in (False, True):
        opts = GradeOptions(figures=False,
                            settings=GradeSettings(duration=3.0, batch_students=batch))
        (row,) = grade("a6", [ws], out=tmp_path / f"out{batch}", robots=robots, jobs=1,
                       progress=False, options=opts)
        tests[batch] = [{k: t[k] for k in ("name", "status", "score", "output", "extra_data")}
                        for t in row["results"]["tests"]]
    assert len(tests[True]) == 3
    assert tests[True] == tests[False]
