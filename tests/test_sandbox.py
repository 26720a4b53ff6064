"""rrbot_lab.sandbox with real processes (no mocks): limits, statuses, isolation.

Every child here is a real Python process run through ``run_isolated``. The
tests that need the root sandbox (network namespace, hidden paths, another
uid) skip with the reason when it is not there (not root, or a container that
refuses namespaces); under ``RRBOT_REQUIRE_SANDBOX=1`` they fail instead.
The non-root sandbox is exercised even as root, by a parent run as ``nobody``.
"""

from __future__ import annotations

import json
import os
import resource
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
from rrbot_lab.errors import OptionError, SandboxError
from rrbot_lab.sandbox import FULL_ISOLATION, Limits, SandboxResult, run_isolated

PY = sys.executable
REQUIRE = os.environ.get("RRBOT_REQUIRE_SANDBOX", "") == "1"
ASSETS = Path(rrbot_lab.__file__).resolve().parent / "assets"
BASIC = ("rlimits", "fresh-tmpdir", "process-group-kill", "no-new-privs")
_PRELUDE = ("import json, os, sys\n"
            "def result(x):\n"
            "    with open(os.environ['RRBOT_RESULT'], 'w') as fh:\n"
            "        json.dump(x, fh)\n")


def child(code: str, *args: str) -> list[str]:
    """argv of a Python child running ``code`` (``result(x)`` writes its JSON result)."""
    return [PY, "-c", _PRELUDE + textwrap.dedent(code), *args]


def gone(marker: str, within: float = 2.0) -> bool:
    """Whether every process with ``marker`` is gone (SIGKILL is delivered asynchronously)."""
    end = time.monotonic() + within
    while procs_with(marker):
        if time.monotonic() > end:
            return False
        time.sleep(0.02)
    return True


@pytest.fixture(scope="module")
def isolation() -> tuple[str, ...]:
    """What isolation this machine gives (one trivial run)."""
    try:
        return run_isolated(child("result(1)")).isolation
    except SandboxError as exc:  # RRBOT_REQUIRE_SANDBOX=1 and not root
        return ("unavailable: " + str(exc),)


def need(isolation: tuple[str, ...], *entries: str) -> None:
    """Skip (or fail under RRBOT_REQUIRE_SANDBOX=1) unless ``entries`` all applied here."""
    missing = [e for e in entries if e not in isolation]
    if not missing:
        return
    why = ("not running as root" if os.geteuid() != 0 else
           f"running as root, but this machine gave only {', '.join(isolation)}")
    if REQUIRE:
        pytest.fail(f"RRBOT_REQUIRE_SANDBOX=1 and {', '.join(missing)} is missing: {why}")
    pytest.skip(f"needs the root sandbox ({', '.join(missing)}): {why}")


# ----- statuses ------------------------------------------------------------------------------
def test_json_result_round_trips():
    """A child that writes JSON: status ok, the value comes back equal, stdout is captured.

    Why: the probe and the grader get their answers only through ``value``.
    """
    data = {"K": [[25.45, 7.67], [6.45, 5.65]], "ok": True, "none": None, "name": "θ₁"}
    res = run_isolated(child(f"print('hello'); result({data!r})"))
    assert isinstance(res, SandboxResult)
    assert (res.status, res.returncode) == ("ok", 0)
    assert res.value == data
    assert res.stdout == "hello\n"
    assert res.message() == "exited normally"
    assert set(BASIC) <= set(res.isolation)


def test_raising_child_is_an_error_naming_its_last_stderr_line():
    """A child that raises: status error, exit status 1, the message ends with the exception.

    Why: a student must see *their* error ("ValueError: …"), not a sandbox traceback.
    """
    res = run_isolated(child("raise ValueError('K must be 2x4, got 4x2')"))
    assert (res.status, res.returncode, res.value) == ("error", 1, None)
    assert res.message() == "exited with status 1: ValueError: K must be 2x4, got 4x2"


def test_invalid_json_keeps_the_status_and_the_message_says_so():
    """A child that writes a broken result: value None, status unchanged, message explains.

    Why: "your code exited normally, but its result file is not valid JSON" is actionable.
    """
    res = run_isolated(child("open(os.environ['RRBOT_RESULT'], 'w').write('{not json')"))
    assert (res.status, res.value) == ("ok", None)
    assert "not valid JSON" in res.result_error
    assert res.message().startswith("exited normally, but its result file is not valid JSON")
    res = run_isolated(child("pass"))
    assert (res.status, res.value) == ("ok", None)
    assert res.message() == "exited normally, but it wrote no result ($RRBOT_RESULT)"


def test_signal_death_is_killed_with_the_signal_name():
    """A child killed by a signal that is no limit of ours: status killed, signal named."""
    res = run_isolated(child("import signal; os.kill(os.getpid(), signal.SIGTERM)"))
    assert (res.status, res.returncode) == ("killed", -15)
    assert res.message() == "was killed by signal SIGTERM"


def test_infinite_loop_is_stopped_by_the_cpu_limit():
    """A busy loop with a 1 s CPU limit: status cpu, stopped by RLIMIT_CPU (SIGXCPU).

    Why: a student's `while True` must cost 1 s of CPU, not the whole wall limit.
    """
    res = run_isolated(child("while True: pass"), limits=Limits(cpu_s=1, wall_s=20))
    assert (res.status, res.returncode) == ("cpu", -24)
    assert res.message() == "ran out of its 1 s of CPU time"
    assert res.wall_s < 10


def test_loop_that_ignores_sigxcpu_is_still_a_cpu_status():
    """Ignoring SIGXCPU gets SIGKILL at the hard limit; the CPU time used says "cpu"."""
    code = "import signal; signal.signal(signal.SIGXCPU, signal.SIG_IGN)\nwhile True: pass"
    res = run_isolated(child(code), limits=Limits(cpu_s=1, wall_s=20))
    assert (res.status, res.returncode) == ("cpu", -9)


def test_sleeper_is_killed_at_the_wall_limit_with_its_process_group():
    """A child (and a grandchild) sleeping forever, 1.5 s wall: timeout, nothing left.

    Why: sleeping uses no CPU, so only the wall limit stops it, and a grader that
    left a process behind per submission would fill the machine.
    """
    marker = f"rrbot-sandbox-test-{uuid.uuid4().hex}"
    code = "import time\nif os.fork() == 0:\n    time.sleep(600)\ntime.sleep(600)"
    res = run_isolated(child(code, marker), limits=Limits(wall_s=1.5))
    assert (res.status, res.returncode) == ("timeout", None)
    assert res.message() == "was killed after 1.5 s of wall time"
    assert 1.5 <= res.wall_s < 6
    assert gone(marker), f"left running: {procs_with(marker)}"


def test_unbounded_allocation_is_a_memory_status():
    """A child allocating without bound under 300 MB of address space: status memory.

    Why: RLIMIT_AS turns the allocation into MemoryError before the machine swaps.
    """
    code = "x = []\nwhile True: x.append(bytearray(10**7))"
    res = run_isolated(child(code), limits=Limits(memory_mb=300))
    assert res.status == "memory"
    assert res.message() == "used more than 300 MB of memory"


def test_flood_is_cut_at_the_output_cap_and_the_parent_stays_small():
    """A child printing forever (both streams): status output, killed at once, ≤ 64 kB kept.

    Why: the cap is enforced while reading, so neither the parent's memory nor the
    disk fills, and a flood costs milliseconds instead of the wall limit.
    """
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    code = "chunk = 'x' * 65536\nwhile True:\n    sys.stdout.write(chunk); sys.stderr.write(chunk)"
    res = run_isolated(child(code), limits=Limits(output_kb=64, wall_s=30))
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    assert (res.status, res.returncode) == ("output", None)
    assert res.message() == "printed more than 64 kB"
    assert len(res.stdout) + len(res.stderr) <= 64 * 1024
    assert res.wall_s < 10
    assert grown_mb < 50


def test_fork_bomb_is_bounded_by_the_process_limit(isolation):
    """A child forking up to 200 sleepers with processes=16: forks fail early, none remain.

    Why: RLIMIT_NPROC counts per uid; the root sandbox gives each run its own uid,
    so the limit is the run's own (uid 0 would not be limited at all).
    """
    if os.geteuid() == 0:
        need(isolation, "unprivileged-user")
    marker = f"rrbot-sandbox-test-{uuid.uuid4().hex}"
    code = """
    import time
    n, err = 0, None
    for _ in range(200):
        try:
            pid = os.fork()
        except OSError as exc:
            err = type(exc).__name__
            break
        if pid == 0:
            time.sleep(30)
            os._exit(0)
        n += 1
    result({"forked": n, "error": err})
    """
    res = run_isolated(child(code, marker), limits=Limits(processes=16, wall_s=20))
    assert res.status == "ok", res.message()
    assert res.value["error"] == "BlockingIOError"
    assert res.value["forked"] < (16 if os.geteuid() == 0 else 40)
    assert gone(marker), f"left running: {procs_with(marker)}"


# ----- files, environment, errors -------------------------------------------------------------
def test_files_are_copied_in_and_the_tmpdir_is_removed(tmp_path):
    """A folder (recursively) and one file are copied in; the directory is gone after.

    Symbolic links are copied as links, never followed by the parent: as root a link
    to a file only the parent can read stays unreadable to the child.
    """
    ws = tmp_path / "ws"
    (ws / "sub").mkdir(parents=True)
    (ws / "helper.py").write_text("X = 1\n")
    (ws / "sub" / "data.txt").write_text("data\n")
    secret = tmp_path / "secret.txt"
    secret.write_text("instructor only\n")
    secret.chmod(0o600)
    (ws / "link.txt").symlink_to(secret)
    single = tmp_path / "student.py"
    single.write_text("print('student')\n")
    code = """
    out = {"cwd": os.getcwd(), "files": sorted(os.path.relpath(os.path.join(r, f))
                                               for r, _d, fs in os.walk('.') for f in fs)}
    out["data"] = open('ws/sub/data.txt').read()
    out["student"] = open('student.py').read()
    out["is_link"] = os.path.islink('ws/link.txt')
    try:
        out["link"] = open('ws/link.txt').read()
    except OSError as exc:
        out["link"] = type(exc).__name__
    result(out)
    """
    res = run_isolated(child(code), files={"ws": ws, "student.py": single, "pkg/s.py": single})
    assert res.status == "ok", res.message()
    v = res.value
    assert v["files"] == ["pkg/s.py", "student.py", "ws/helper.py", "ws/link.txt",
                          "ws/sub/data.txt"]
    assert (v["data"], v["student"], v["is_link"]) == ("data\n", "print('student')\n", True)
    assert not os.path.exists(v["cwd"])
    if "unprivileged-user" in res.isolation:
        assert v["link"] in ("PermissionError", "FileNotFoundError")


def test_environment_is_not_inherited_but_env_and_python_path_are_given(tmp_path, monkeypatch):
    """The parent's variables (secrets) stay out; ``env`` and ``python_path`` go in.

    Why: a grader's environment may hold tokens; the child gets only what it needs.
    """
    monkeypatch.setenv("RRBOT_TEST_SECRET", "s3cret")
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "given_module.py").write_text("ANSWER = 42\n")
    code = """
    import given_module
    result({"env": dict(os.environ), "answer": given_module.ANSWER, "cwd": os.getcwd()})
    """
    res = run_isolated(child(code), env={"MY_OPTION": "on"}, python_path=[lib])
    assert res.status == "ok", res.message() + res.stderr
    env = res.value["env"]
    assert "RRBOT_TEST_SECRET" not in env
    assert env["MY_OPTION"] == "on"
    assert res.value["answer"] == 42
    assert env["HOME"] == res.value["cwd"]
    assert env["RRBOT_RESULT"] and env["OPENBLAS_NUM_THREADS"] == "1"


def test_what_cannot_run_raises_a_sandbox_error(tmp_path):
    """A missing program, a bad file name, a missing file, a bad limit: errors, not results."""
    with pytest.raises(SandboxError, match="could not run /nonexistent/program"):
        run_isolated(["/nonexistent/program"])
    with pytest.raises(SandboxError, match="relative path"):
        run_isolated(child("pass"), files={"../up.py": tmp_path})
    with pytest.raises(SandboxError, match="does not exist"):
        run_isolated(child("pass"), files={"a.py": tmp_path / "missing.py"})
    with pytest.raises(OptionError, match="cpu_s"):
        Limits(cpu_s=0)


# ----- isolation (root) -----------------------------------------------------------------------
def test_root_sandbox_applies_full_isolation(isolation):
    """As root every piece of FULL_ISOLATION applies (what CI must get)."""
    need(isolation, *FULL_ISOLATION)
    assert "no-capabilities" not in isolation


def test_hidden_paths_cannot_be_read(isolation, tmp_path):
    """Hidden folders and files cannot be read; the same path is readable when not hidden.

    Why: the instructor's robot files and the reference solutions must be out of a
    submission's reach; the package's own assets stand in for them (readable by
    anyone otherwise), and a robot file in the test's own folder for the grader's.
    """
    need(isolation, "unprivileged-user")
    instructor = tmp_path / "instructor"
    instructor.mkdir()
    robots = instructor / "robots.toml"
    robots.write_text("[[case]]\nname = 'hidden'\n")
    code = """
    out = {}
    for path in sys.argv[1:]:
        try:
            out[path] = open(path).read()[:20]
        except OSError as exc:
            out[path] = type(exc).__name__
    out["listing"] = sorted(os.listdir(sys.argv[1].rsplit('/', 1)[0]))
    result(out)
    """
    urdf = str(ASSETS / "rrbot.urdf")
    seen = run_isolated(child(code, urdf))
    assert seen.value[urdf].startswith("<")  # readable when not hidden
    res = run_isolated(child(code, urdf, str(robots)), hide=[ASSETS, instructor])
    assert res.status == "ok", res.message()
    assert res.value[urdf] == "FileNotFoundError"
    assert res.value[str(robots)] in ("FileNotFoundError", "PermissionError")
    assert res.value["listing"] == []
    assert f"hidden:{ASSETS}" in res.isolation
    one = run_isolated(child(code, urdf), hide=[ASSETS / "rrbot.urdf"])
    assert one.value[urdf] == "PermissionError"


def test_parent_listener_on_loopback_cannot_be_reached(isolation):
    """A TCP listener the test opens on 127.0.0.1 gets no connection from the child.

    Why: a submission must not talk to the grader, a Dask scheduler or a ROS master
    on the machine; in its network namespace only its own loopback exists.
    """
    need(isolation, "no-network")
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        server.setblocking(False)
        code = """
        import socket
        try:
            socket.create_connection(("127.0.0.1", int(sys.argv[1])), timeout=3).close()
            got = "connected"
        except OSError as exc:
            got = type(exc).__name__
        result({"connect": got, "interfaces": [n for _i, n in socket.if_nameindex()]})
        """
        res = run_isolated(child(code, str(server.getsockname()[1])))
        with pytest.raises(BlockingIOError):
            server.accept()
    assert res.status == "ok", res.message()
    assert res.value["connect"] == "ConnectionRefusedError"
    assert res.value["interfaces"] == ["lo"]


def test_writes_outside_its_directories_fail(isolation, tmp_path):
    """Writing into the test's tmp_path, the venv or the shared /tmp never reaches the host.

    Why: a submission must not plant files in the checkout, the venv (code the
    grader imports next) or other users' /tmp; its cwd and $TMPDIR stay writable.
    """
    need(isolation, "unprivileged-user", "private-tmp")
    name = f"rrbot-sandbox-escape-{uuid.uuid4().hex}"
    targets = [str(tmp_path / "escape.txt"), os.path.join(sys.prefix, name), f"/tmp/{name}"]
    code = """
    out = {}
    for path in sys.argv[1:] + ["mine.txt", os.path.join(os.environ["TMPDIR"], "t.txt")]:
        try:
            with open(path, "w") as fh:
                fh.write("x")
            out[path] = "wrote"
        except OSError as exc:
            out[path] = type(exc).__name__
    result(out)
    """
    try:
        res = run_isolated(child(code, *targets))
        assert res.status == "ok", res.message()
        v = res.value
        assert v[targets[0]] in ("PermissionError", "FileNotFoundError", "OSError")
        assert v[targets[1]] in ("PermissionError", "OSError")  # EACCES or EROFS
        assert v["mine.txt"] == "wrote"
        assert list(v.values())[-1] == "wrote"
        for t in targets:
            assert not os.path.exists(t), f"the child wrote {t} on the host"
    finally:
        for t in targets:
            if os.path.exists(t):
                os.unlink(t)


def test_process_that_leaves_the_group_dies_with_the_run(isolation):
    """A grandchild that calls setsid() (out of the process group) ends with the run.

    Why: as root the run has its own PID namespace; when it ends, the kernel kills
    everything in it, wherever it moved itself.
    """
    need(isolation, "pid-namespace")
    marker = f"rrbot-sandbox-test-{uuid.uuid4().hex}"
    code = """
    import time
    if os.fork() == 0:
        os.setsid()
        time.sleep(600)
    result("parent done")
    """
    res = run_isolated(child(code, marker))
    assert (res.status, res.value) == ("ok", "parent done")
    assert gone(marker, within=0.5), f"left running: {procs_with(marker)}"


def test_root_falls_back_to_uid_0_without_capabilities_when_a_path_is_private(
        isolation, tmp_path, monkeypatch):
    """A python_path folder only root can read: the child keeps uid 0 but no capabilities.

    The isolation says so (``no-capabilities``, ``uid-0:…``); hidden files stay
    hidden and the rest of the file system stays read-only, so it still cannot
    write the venv. (RRBOT_REQUIRE_SANDBOX=1 would refuse this weaker run: unset here.)
    """
    need(isolation, "unprivileged-user", "read-only-fs")
    monkeypatch.delenv("RRBOT_REQUIRE_SANDBOX", raising=False)
    private = tmp_path / "private"
    private.mkdir(mode=0o700)
    (private / "private_module.py").write_text("X = 7\n")
    code = """
    import private_module
    out = {"uid": os.getuid(), "x": private_module.X}
    for path in sys.argv[1:]:
        try:
            with open(path, "a") as fh:
                fh.write("")
            out[path] = "opened"
        except OSError as exc:
            out[path] = type(exc).__name__
    result(out)
    """
    urdf = str(ASSETS / "rrbot.urdf")
    venv_file = os.path.join(sys.prefix, "pyvenv.cfg")
    res = run_isolated(child(code, urdf, venv_file), python_path=[private],
                       hide=[ASSETS / "rrbot.urdf"])
    assert res.status == "ok", res.message() + res.stderr
    assert "unprivileged-user" not in res.isolation
    assert "no-capabilities" in res.isolation
    assert any(i.startswith("uid-0:") and str(private) in i for i in res.isolation)
    assert (res.value["uid"], res.value["x"]) == (0, 7)
    assert res.value[urdf] == "PermissionError"
    assert res.value[venv_file] == "OSError"  # EROFS


# ----- not root -------------------------------------------------------------------------------
def test_unprivileged_parent_gets_the_basic_sandbox():
    """Run as ``nobody``: rlimits, fresh tmpdir and group kill only, said in ``isolation``;
    RRBOT_REQUIRE_SANDBOX=1 then refuses to run at all.

    Why: a student runs ``rrbot check`` as themselves; the sandbox must still limit
    and report honestly how little it isolates. As root (CI), this runs a small
    parent as ``nobody`` with Debian's /usr/bin/python3.
    """
    src = str(ASSETS.parent.parent)
    script = textwrap.dedent(f"""
        import json, os, sys
        sys.path.insert(0, {src!r})
        from rrbot_lab.errors import SandboxError
        from rrbot_lab.sandbox import Limits, run_isolated
        py = sys.executable
        ok = run_isolated([py, "-c", "import os, json; json.dump(os.getuid(), "
                                     "open(os.environ['RRBOT_RESULT'], 'w'))"])
        loop = run_isolated([py, "-c", "import os, time\\nos.fork()\\ntime.sleep(600)",
                             sys.argv[1]], limits=Limits(wall_s=1))
        os.environ["RRBOT_REQUIRE_SANDBOX"] = "1"
        try:
            run_isolated([py, "-c", "pass"])
            refused = False
        except SandboxError:
            refused = True
        print(json.dumps({{"uid": os.getuid(), "value": ok.value, "iso": ok.isolation,
                          "loop": loop.status, "refused": refused}}))
    """)
    marker = f"rrbot-sandbox-test-{uuid.uuid4().hex}"
    if os.geteuid() == 0:
        setpriv, py3 = shutil.which("setpriv"), "/usr/bin/python3"
        if setpriv is None or not os.access(py3, os.X_OK):
            pytest.skip("needs setpriv and /usr/bin/python3 to run a parent as nobody")
        blocked = [p for p in Path(src).parents if not os.stat(p).st_mode & 0o001]
        if blocked:
            pytest.skip(f"{blocked[-1]} cannot be entered by nobody: the package is unreachable")
        cmd = [setpriv, "--reuid=nobody", "--regid=nogroup", "--clear-groups", py3]
    else:
        cmd = [PY]
    env = {"PATH": os.defpath, "LANG": "C.UTF-8"}
    out = subprocess.run([*cmd, "-c", script, marker], capture_output=True, text=True,
                         timeout=60, cwd="/", env=env)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got["value"] == got["uid"] != 0
    assert tuple(got["iso"]) == BASIC
    assert got["loop"] == "timeout"
    assert got["refused"] is True
    assert gone(marker), f"left running: {procs_with(marker)}"
