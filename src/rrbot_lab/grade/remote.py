"""The trusted side of a sandboxed controller: :class:`ControllerHost`, :class:`RemoteController`.

A :class:`ControllerHost` keeps one sandboxed child (``python -m
rrbot_lab.grade.host``, started by :func:`rrbot_lab.sandbox.start_isolated`)
for one submission and talks to it by the lines of :mod:`.protocol`. Its
:meth:`~ControllerHost.new` builds the student's controller *in the child*
and returns a :class:`RemoteController`: a :class:`~rrbot_lab.control.base.Controller`
whose ``reset``, ``advance``, ``output`` and ``signals`` are requests to the
child, so the simulator's :class:`~rrbot_lab.sim.core.SampleLoop` samples it
like any controller while the robot, the checks and the score stay here.

Everything the child answers is checked before it is used: the answer must
carry the request's ``id``, torques must be two finite numbers, a state a
flat list of finite numbers that keeps its length, signals numbers by name.
A child that does not answer within the call's timeout, dies, floods its
output or sends anything else is stopped, and the run ends with a
:class:`ChildFault` naming what happened (``kind``: ``timeout``, ``memory``,
``cpu``, ``output``, ``crashed``, ``garbage``, ``wall``); the next request
starts a fresh child. A fault of the student's code that the child reports
(it raised, returned a wrong torque) ends the run the same way, as a
:class:`~rrbot_lab.sim.core.ControllerFault` whose ``info`` says what it was.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control.base import Controller
from ..control.batched import ControllerBatch
from ..sandbox import IsolatedProcess, Limits, start_isolated
from ..sim.core import ControllerFault
from . import protocol

__all__ = ["ChildFault", "ControllerHost", "HostLimits", "LoadFailure", "RemoteBatch",
           "RemoteController"]


@dataclass(frozen=True, kw_only=True)
class HostLimits:
    """Time and resource limits of a submission's sandboxed child.

    Attributes
    ----------
    startup_s : float
        Seconds to start: the interpreter, NumPy, rrbot-lab and the student's modules.
    new_s : float
        Seconds for one controller's constructor, or one design-function call.
    call_s : float
        Seconds for one ``reset``, ``advance`` or ``output`` answer; more is a hang.
    wall_s : float
        Wall-clock seconds of the child's whole life (all its cases).
    cpu_s : float
        CPU seconds of the child's whole life.
    memory_mb : int
        Address space, MiB.
    output_kb : int
        What it may print (stderr, and answers not yet read), KiB.
    """

    startup_s: float = 60.0  # s
    new_s: float = 30.0  # s
    call_s: float = 2.0  # s
    wall_s: float = 1800.0  # s
    cpu_s: float = 1800.0  # s
    memory_mb: int = 1024  # MiB
    output_kb: int = 256  # KiB

    def __post_init__(self) -> None:
        from ..errors import OptionError

        for name in ("startup_s", "new_s", "call_s", "wall_s", "cpu_s", "memory_mb",
                     "output_kb"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise OptionError(f"grader limit {name} must be a positive number, not {v!r}")


class ChildFault(ControllerFault):
    """The sandboxed child itself failed (it hung, died, flooded or broke the protocol).

    Attributes
    ----------
    kind : str
        ``timeout`` (a call took longer than allowed), ``memory``, ``cpu``,
        ``output`` (flood), ``crashed`` (ended by itself), ``garbage`` (sent
        something that is not the answer), ``wall`` (its life's time limit).
    op : str
        The request it failed on (``output``, ``new`` …).
    t : float or None
        The run's time of that request, s.
    """

    def __init__(self, status: str, *, kind: str, op: str, t: float | None = None,
                 detail: str = "") -> None:
        super().__init__(status, detail)
        self.kind = kind
        self.op = op
        self.t = t
        self.info = {"kind": kind, "method": op, "type": "", "where": ""}


class LoadFailure(Exception):
    """The student's controller or design function could not be built or called (one line)."""

    def __init__(self, message: str, *, fault: ChildFault | None = None) -> None:
        super().__init__(message)
        self.fault = fault


def _one_line(text: str, width: int = 400) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= width else text[:width - 1] + "…"


class ControllerHost:
    """One submission's sandboxed child, restarted after it fails.

    Parameters
    ----------
    files : mapping of str to Path
        The submission's files, by their names in the child's working directory.
    preload : sequence of str
        Module files the child imports at start-up (its own import errors then
        show before the first run).
    hide : sequence of Path
        What the child must not read (the robot files, the reference solutions,
        other submissions, the output folder).
    limits : HostLimits
    python_path : sequence of Path
        Folders the child needs readable (the generated-model cache).
    env : mapping, optional
        Extra environment of the child.
    """

    def __init__(self, files: Mapping[str, Path], *, preload: Sequence[str] = (),
                 hide: Sequence[Path] = (), limits: HostLimits = HostLimits(),
                 python_path: Sequence[Path] = (), env: Mapping[str, str] | None = None
                 ) -> None:
        self.files = dict(files)
        self.preload = list(preload)
        self.hide = list(hide)
        self.limits = limits
        self.python_path = list(python_path)
        self.env = dict(env or {})
        self.proc: IsolatedProcess | None = None
        self.starts = 0
        self.isolation: tuple[str, ...] = ()
        self.import_errors: dict[str, str] = {}
        self.startup_s: list[float] = []
        self._id = 0

    # ----- the child's life ---------------------------------------------------------------
    def _start(self) -> None:
        import time

        lim = self.limits
        argv = [sys.executable, "-m", "rrbot_lab.grade.host", *self.preload]
        t0 = time.perf_counter()
        self.proc = start_isolated(
            argv, files=self.files, hide=self.hide, python_path=self.python_path,
            env={"MPLBACKEND": "Agg", **self.env},
            limits=Limits(cpu_s=lim.cpu_s, wall_s=lim.wall_s, memory_mb=lim.memory_mb,
                          output_kb=lim.output_kb, processes=16))
        self.starts += 1
        self.isolation = self.proc.isolation
        line = self.proc.read_line(timeout=lim.startup_s)
        msg = protocol.decode(line)
        if msg is None or msg.get("ready") is not True:
            raise self._failed("start", None, line is None, timeout=lim.startup_s)
        errors = msg.get("import_errors")
        self.import_errors = {str(k): _one_line(v) for k, v in errors.items()} \
            if isinstance(errors, dict) else {}
        self.startup_s.append(time.perf_counter() - t0)

    def close(self):
        """Stop the child (if one runs); its :class:`~rrbot_lab.sandbox.SandboxResult` or None."""
        proc, self.proc = self.proc, None
        return proc.close() if proc is not None else None

    def __enter__(self) -> ControllerHost:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _failed(self, op: str, t: float | None, silent: bool, *, timeout: float) -> ChildFault:
        """Stop the child and say what happened to it (it did not answer ``op`` properly)."""
        proc = self.proc
        hung = silent and proc is not None and proc.alive
        res = self.close()
        lim = self.limits
        when = "" if t is None else f" at t = {t:.3f} s"
        status = res.status if res is not None else "killed"
        if hung:
            kind = "timeout"
            text = (f"your controller did not answer {op}{when} within {timeout:g} s (it may "
                    "loop forever or be far too slow); its process was stopped")
        elif status == "memory":
            kind, text = "memory", (f"your controller's process ran out of memory (more than "
                                    f"{lim.memory_mb:g} MB) during {op}{when}")
        elif status == "cpu":
            kind, text = "cpu", (f"your controller's process used up its {lim.cpu_s:g} s of "
                                 f"CPU time during {op}{when}")
        elif status == "output":
            kind, text = "output", (f"your controller's process printed more than "
                                    f"{lim.output_kb:g} kB (during {op}{when}); it was stopped")
        elif status == "timeout":
            kind, text = "wall", (f"your controller's process reached the grader's time limit "
                                  f"of {lim.wall_s:g} s (during {op}{when})")
        elif silent:
            tail = res.message() if res is not None else "ended"
            kind, text = "crashed", f"your controller's process {tail} during {op}{when}"
        else:
            kind, text = "garbage", (f"your controller's process sent something that is not "
                                     f"the answer to {op}{when}; only rrbot-lab may write "
                                     "to the grader's channel")
        return ChildFault(_one_line(text), kind=kind, op=op, t=t,
                          detail=res.stderr[-4000:] if res is not None else "")

    def request(self, op: str, *, timeout: float, at: float | None = None, **fields) -> dict:
        """Send one request and return the child's checked answer (without ``id``).

        Raises
        ------
        ChildFault
            The child did not answer in time, died, flooded, or answered garbage
            (it has been stopped; the next request starts a new one).
        """
        if self.proc is None:
            self._start()
        self._id += 1
        rid = self._id
        proc = self.proc
        if not proc.write_line(protocol.encode({"id": rid, "op": op, **fields}),
                               timeout=timeout):
            raise self._failed(op, at, True, timeout=timeout)
        line = proc.read_line(timeout=timeout)
        if line is None:
            raise self._failed(op, at, True, timeout=timeout)
        msg = protocol.decode(line)
        if msg is None or msg.get("id") != rid:
            raise self._failed(op, at, False, timeout=timeout)
        msg.pop("id")
        return msg

    # ----- what the grader asks -----------------------------------------------------------
    def new(self, spec: str, *, params: dict, options: dict | None = None) -> RemoteController:
        """Build ``FILE.py[:Class]`` in the child and return its proxy.

        Raises
        ------
        LoadFailure
            The class could not be built (its one-line reason), or the child failed.
        """
        try:
            msg = self.request("new", timeout=self.limits.new_s, spec=spec, params=params,
                               options=options or {})
        except ChildFault as fault:
            raise LoadFailure(fault.status, fault=fault) from None
        ok, name, measures = self._loaded(msg)
        return RemoteController(self, spec=spec, name=_one_line(name, 80), measures=measures,
                                needs_acceleration=bool(ok.get("needs_acceleration")),
                                own_advance=bool(ok.get("advance")),
                                has_signals=bool(ok.get("signals")))

    def new_many(self, spec: str, *, n: int, params: dict, options: dict | None = None
                 ) -> list[RemoteController]:
        """``n`` instances of ``FILE.py[:Class]`` in the child (one per test robot), as proxies
        that :func:`rrbot_lab.control.batched.batch_controllers` answers together
        (:class:`RemoteBatch`: one request per sample for all of them).

        Raises
        ------
        LoadFailure
            As :meth:`new`.
        """
        try:
            msg = self.request("new_many", timeout=self.limits.new_s * n, spec=spec,
                               params=params, options=options or {}, n=int(n))
        except ChildFault as fault:
            raise LoadFailure(fault.status, fault=fault) from None
        ok, name, measures = self._loaded(msg, n=n)
        group = _Group(self, n)
        return [RemoteController(self, spec=spec, name=_one_line(name, 80), measures=measures,
                                 needs_acceleration=bool(ok.get("needs_acceleration")),
                                 own_advance=bool(ok.get("advance")),
                                 has_signals=bool(ok.get("signals")), group=(group, i))
                for i in range(n)]

    def _loaded(self, msg: dict, *, n: int | None = None) -> tuple[dict, str, str]:
        """(reply, class name, measures) of the child's answer to ``new``/``new_many``.

        Raises
        ------
        LoadFailure
            The child reported an error, or answered something malformed (or for
            another number of instances than ``n``).
        """
        ok = msg.get("ok")
        if not isinstance(ok, dict) or (n is not None and ok.get("n") != n):
            error = msg.get("error")
            if isinstance(error, str):
                raise LoadFailure(_one_line(error))
            fault = self._failed("new", None, False, timeout=self.limits.new_s)
            raise LoadFailure(fault.status, fault=fault)
        measures = ok.get("measures")
        name = ok.get("class")
        if measures not in ("state", "positions") or not isinstance(name, str):
            fault = self._failed("new", None, False, timeout=self.limits.new_s)
            raise LoadFailure(fault.status, fault=fault)
        return ok, name, measures

    def call(self, module: str, function: str, *, args: list, index: int | None = None
             ) -> np.ndarray:
        """``module.function(*args)[index]`` computed in the child, as a float array.

        Raises
        ------
        LoadFailure
            The function is missing, raised, or returned something that is not numbers.
        """
        try:
            msg = self.request("call", timeout=self.limits.new_s, module=module,
                               function=function, args=args, index=index)
        except ChildFault as fault:
            raise LoadFailure(fault.status, fault=fault) from None
        if "value" not in msg:
            error = msg.get("error")
            if isinstance(error, str):
                raise LoadFailure(_one_line(error))
            fault = self._failed("call", None, False, timeout=self.limits.new_s)
            raise LoadFailure(fault.status, fault=fault)
        try:
            value = np.asarray(msg["value"], dtype=float)
        except (TypeError, ValueError):
            raise LoadFailure(f"{function}() returned something that is not an array of "
                              "numbers") from None
        if value.size > protocol.MAX_STATE:
            raise LoadFailure(f"{function}() returned {value.size} numbers; far too many")
        return value


class RemoteController(Controller):
    """A student's controller living in a sandboxed child (see the module notes).

    Built by :meth:`ControllerHost.new`; the class attributes the simulator
    reads (``measures``, ``needs_acceleration``) are the student's class's.

    Attributes
    ----------
    name : str
        The student's class name.
    fault_info : dict or None
        What ended the last run when the controller was at fault: ``kind``
        (``raised``, ``bad-output``, ``diverged`` or a :class:`ChildFault`
        kind), ``method``, ``type`` (an exception's class name) and ``where``
        (``file.py:LINE``).
    """

    def __init__(self, host: ControllerHost, *, spec: str, name: str, measures: str,
                 needs_acceleration: bool, own_advance: bool, has_signals: bool,
                 group: tuple[_Group, int] | None = None) -> None:
        super().__init__()
        self.group = group  # (its new_many, its index there), or None for a lone proxy
        self._host = host
        self.spec = spec
        self.name = name
        self.measures = measures  # shadows the class attribute, as the student's class set it
        self.needs_acceleration = needs_acceleration
        self.own_advance = own_advance
        self.has_signals = has_signals
        self._n: int | None = None
        self._sig: tuple[float, dict] | None = None
        self._sig_shape: dict | None = None
        self.fault_info: dict | None = None
        self.calls = 0

    def describe(self) -> str:
        """``file.py:Class (sandboxed)``, for the run's report."""
        return f"{self.spec.rpartition(':')[0] or self.spec}:{self.name} (sandboxed)"

    # ----- the requests -------------------------------------------------------------------
    def _ask(self, op: str, at: float | None, **fields) -> dict:
        self.calls += 1
        lim = self._host.limits
        try:
            msg = self._host.request(op, timeout=lim.call_s, at=at, **fields)
        except ChildFault as fault:
            self.fault_info = dict(fault.info)
            raise
        fault = msg.get("fault")
        if isinstance(fault, dict) and isinstance(fault.get("status"), str):
            info = {k: _one_line(str(fault.get(k, "")), 120)
                    for k in ("kind", "method", "type", "where")}
            if info["kind"] not in ("raised", "bad-output", "diverged"):
                info["kind"] = "raised"
            if info["type"] in ("MemoryError", "RecursionError"):
                info["kind"] = "memory" if info["type"] == "MemoryError" else "raised"
            self.fault_info = info
            raise ControllerFault(_one_line(fault["status"]))
        return msg

    def _garbage(self, op: str, t: float | None, what: str):
        self._host.close()
        self.fault_info = {"kind": "garbage", "method": op, "type": "", "where": ""}
        when = "" if t is None else f" at t = {t:.3f} s"
        return ControllerFault(f"your controller's process answered {op}{when} with {what}; "
                               "only rrbot-lab may write to the grader's channel")

    def _take_state(self, msg: dict, op: str, t: float | None) -> None:
        state = protocol.finite_list(msg.get("state"))
        if state is None:
            raise self._garbage(op, t, "a state that is not a list of finite numbers")
        if self._n is not None and len(state) != self._n:
            raise ControllerFault(f"controller {self.name}.advance changed the size of its "
                                  f"state from {self._n} to {len(state)} at t = {t:.3f} s")
        self._n = len(state)
        self.state = np.array(state, dtype=float)

    # ----- the Controller contract --------------------------------------------------------
    def reset(self, y0: np.ndarray | None = None) -> None:
        """``initial_state(y0)`` in the child; the state comes back here."""
        self._n = None
        self._sig = None
        self._sig_shape = None
        self.fault_info = None
        y = [] if y0 is None else np.asarray(y0, dtype=float).ravel().tolist()
        self._take_state(self._ask("reset", 0.0, y0=y), "reset", 0.0)

    def advance(self, t: float, y: np.ndarray, u: np.ndarray, dt: float) -> None:
        """One sample of the child's state (y, u held); nothing to ask when it has none."""
        if not self.own_advance and not self._n:
            return
        msg = self._ask("advance", t, t=float(t), y=np.asarray(y, dtype=float).tolist(),
                        u=np.asarray(u, dtype=float).tolist(), dt=float(dt))
        self._take_state(msg, "advance", t)

    def output(self, t: float, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The child's torques (2,) N·m; its signals of this sample wait for :meth:`signals`."""
        msg = self._ask("output", t, t=float(t), y=np.asarray(y, dtype=float).tolist(),
                        z=np.asarray(z, dtype=float).tolist())
        u = protocol.finite_list(msg.get("u"), n=2)
        if u is None:
            raise self._garbage("output", t, "torques that are not two finite numbers")
        if self.has_signals:
            clean = _signals(msg.get("signals", {}))
            if clean is None:
                raise self._garbage("output", t, "signals that are not numbers by name")
            shape = {k: np.shape(v) for k, v in clean.items()}
            if self._sig_shape is None:
                self._sig_shape = shape
            elif shape != self._sig_shape:
                self.fault_info = {"kind": "bad-output", "method": "signals", "type": "",
                                   "where": ""}
                raise ControllerFault(f"controller {self.name}.signals returned other names or "
                                      f"sizes at t = {t:.3f} s than at the first sample; it "
                                      "must return the same every time")
            self._sig = (float(t), clean)
        return np.array(u, dtype=float)

    def signals(self, t: float, y: np.ndarray, z: np.ndarray) -> dict:
        """The signals the child sent with this sample's torques."""
        if not self.has_signals or self._sig is None or self._sig[0] != float(t):
            return {}
        return self._sig[1]

    @classmethod
    def batch(cls, controllers: list[RemoteController]) -> RemoteBatch | None:
        """The proxies of one ``new_many``, in its order, as one :class:`RemoteBatch`."""
        g = controllers[0].group
        if g is None or len(controllers) != g[0].n or \
                any(c.group is None or c.group[0] is not g[0] or c.group[1] != i
                    for i, c in enumerate(controllers)):
            return None
        return RemoteBatch(controllers)


class _Group:
    """One ``new_many``: its host and size."""

    def __init__(self, host: ControllerHost, n: int) -> None:
        self.host = host
        self.n = n


class RemoteBatch(ControllerBatch):
    """The N controllers of one ``new_many`` answered by their child in one request per call.

    Per robot, the same answers and checks as :class:`RemoteController`'s (its
    fault becomes that robot's fault, with ``fault_info`` on its proxy). When
    the child itself fails (hangs, dies, floods, sends garbage), every robot
    still running gets that :class:`ChildFault`; the grader then runs those
    cases again one by one in a fresh child, so which case it failed on is
    decided as without a batch.
    """

    vectorized = False
    rerun_faults = False

    def __init__(self, controllers) -> None:
        super().__init__(controllers)
        first = controllers[0]
        self.host = first._host
        self.logs_signals = first.has_signals
        self.own_advance = first.own_advance
        self.child_fault: ChildFault | None = None
        self._sig: list | None = None

    def _ask(self, op: str, at: float, **fields) -> dict:
        t = at
        which = np.flatnonzero(self.active).tolist()
        lim = self.host.limits
        for c in self.controllers:
            c.calls += 1
        try:
            msg = self.host.request(op, timeout=lim.call_s * max(1, len(which)), at=t,
                                    which=which, **fields)
        except ChildFault as fault:
            self.child_fault = fault
            for i in which:
                self.faults[i] = fault
                self.controllers[i].fault_info = dict(fault.info)
            return {}
        each, faults = msg.get("each"), msg.get("faults")
        if not isinstance(each, dict) or not isinstance(faults, dict):
            fault = self._garbage(op, t)
            for i in which:
                self.faults[i] = fault
            return {}
        for k, f in faults.items():
            i = int(k) if str(k).isdigit() else -1
            if i in which and isinstance(f, dict) and isinstance(f.get("status"), str):
                info = {key: _one_line(str(f.get(key, "")), 120)
                        for key in ("kind", "method", "type", "where")}
                if info["kind"] not in ("raised", "bad-output", "diverged"):
                    info["kind"] = "raised"
                if info["type"] in ("MemoryError", "RecursionError"):
                    info["kind"] = "memory" if info["type"] == "MemoryError" else "raised"
                self.controllers[i].fault_info = info
                self.faults[i] = ControllerFault(_one_line(f["status"]))
        return {int(k): v for k, v in each.items() if str(k).isdigit() and isinstance(v, dict)}

    def _garbage(self, op: str, t: float) -> ControllerFault:
        self.host.close()
        fault = ChildFault(f"your controller's process answered {op} at t = {t:.3f} s with "
                           "something that is not the answer; only rrbot-lab may write to "
                           "the grader's channel", kind="garbage", op=op, t=t)
        self.child_fault = fault
        for i in np.flatnonzero(self.active).tolist():
            self.controllers[i].fault_info = dict(fault.info)
        return fault

    def _states(self, answers: dict, op: str, t: float) -> None:
        rows = {}
        for i, a in answers.items():
            st = protocol.finite_list(a.get("state"))
            if st is None:
                self.faults[i] = self._garbage(op, t)
                continue
            rows[i] = st
        sizes = {len(v) for v in rows.values()} | ({self.state.shape[1]} if self.state.size
                                                   else set())
        size = max(sizes) if sizes else 0
        if self.state.shape[1] != size:
            self.state = np.zeros((self.n, size))
        for i, st in rows.items():
            if len(st) != size:
                c = self.controllers[i]
                self.faults[i] = ControllerFault(
                    f"controller {c.name}.advance changed the size of its state at "
                    f"t = {t:.3f} s")
                continue
            self.state[i] = st

    def reset(self, Y0) -> None:
        """Every robot's ``initial_state(y0)`` in one request."""
        self.faults = {}
        self.state = np.zeros((self.n, 0))
        for c in self.controllers:
            c.fault_info = None
        answers = self._ask("reset_many", 0.0, y0=np.asarray(Y0, dtype=float).tolist())
        self._states(answers, "reset", 0.0)

    @property
    def stateful(self) -> bool:
        """Whether advance asks the child anything."""
        return self.own_advance or self.n_state > 0

    def advance(self, t, Y, U, dt) -> None:
        """One sample of every robot's state (y, u held)."""
        if not self.stateful:
            return
        answers = self._ask("advance_many", float(t), t=float(t), dt=float(dt),
                            y=np.asarray(Y, dtype=float).tolist(),
                            u=np.asarray(U, dtype=float).tolist())
        self._states(answers, "advance", float(t))

    def output(self, t, Y, Z) -> np.ndarray:
        """Every robot's torques (N, 2); their signals wait for :meth:`signals`."""
        t = float(t)
        answers = self._ask("output_many", t, t=t, y=np.asarray(Y, dtype=float).tolist(),
                            z=np.asarray(Z, dtype=float).tolist())
        U = np.zeros((self.n, 2))
        self._sig = [None] * self.n
        for i, a in answers.items():
            u = protocol.finite_list(a.get("u"), n=2)
            if u is None:
                self.faults[i] = self._garbage("output", t)
                continue
            U[i] = u
            if self.logs_signals:
                clean = _signals(a.get("signals", {}))
                if clean is None:
                    self.faults[i] = self._garbage("output", t)
                    continue
                self._sig[i] = clean
        return U

    def signals(self, t, Y, Z) -> dict:
        """The signals each robot's controller sent with this sample's torques."""
        from ..control.batched import stack_signals

        return stack_signals(self._sig or [None] * self.n)


def _signals(sig) -> dict | None:
    """Signals by name (at most 32, each a number or at most 64 numbers), or None."""
    if not isinstance(sig, dict) or len(sig) > 32:
        return None
    out = {}
    for k, v in sig.items():
        if not isinstance(k, str) or len(k) > 64:
            return None
        if isinstance(v, bool):
            return None
        if isinstance(v, (int, float)):
            out[k] = float(v)
            continue
        vals = protocol.number_list(v, max_len=64)
        if vals is None:
            return None
        out[k] = np.array(vals, dtype=float)
    return out
