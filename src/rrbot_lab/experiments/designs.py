"""Designs remembered: an experiment's ``build`` is pure, so equal inputs give an equal design.

:func:`design` returns what ``exp.build(params, options)`` returns, computed
once per distinct (experiment, design parameters, options) in a process and
handed out as fresh deep copies afterwards: a run never sees the state a
previous run left in its controller, and editing a returned ``design`` dict
changes nothing remembered. The key holds every input exactly (floats by
their bits, arrays by dtype, shape and bytes), so a changed option, however
small, is a new design; inputs that cannot be keyed (an object without a
value form) are designed afresh every time. Runs (simulations) are never
remembered: only the design step.

>>> from rrbot_lab.experiments.registry import get
>>> from rrbot_lab.params import course
>>> clear()
>>> _, first = design(get("a2-lqr"), course(), {})
>>> _, again = design(get("a2-lqr"), course(), {})
>>> first == again and first is not again, info()["hits"], info()["size"]
(True, 1, 1)
"""

from __future__ import annotations

import copy
import threading
from collections import OrderedDict
from typing import TYPE_CHECKING, Any

from .base import resolve

if TYPE_CHECKING:
    from ..control.base import Controller
    from ..params import RobotParams
    from .base import Experiment

__all__ = ["MAX_DESIGNS", "clear", "design", "info"]

#: designs kept per process (least recently used dropped first)
MAX_DESIGNS = 128

_CACHE: OrderedDict[tuple, tuple[Controller, dict]] = OrderedDict()
_STATS = {"hits": 0, "misses": 0, "unkeyable": 0}
_LOCK = threading.Lock()  # runs in threads (the live view, thread pools) share the memory


class _Unkeyable(Exception):
    """An input without an exact, hashable value form."""


def _key(v: Any) -> Any:
    """An exact, hashable form of an option value (raises _Unkeyable)."""
    if v is None or isinstance(v, (bool, int, str)):
        return (type(v).__name__, v)
    if isinstance(v, float):
        return ("float", v.hex())  # exact: -0.0 and 0.0 differ, as they may in a design
    if isinstance(v, complex):
        return ("complex", v.real.hex(), v.imag.hex())
    if isinstance(v, (list, tuple)):
        return (type(v).__name__, tuple(_key(x) for x in v))
    if isinstance(v, dict):
        return ("dict", tuple(sorted((str(k), _key(x)) for k, x in v.items())))
    if type(v).__module__ == "numpy":
        import numpy as np

        if isinstance(v, np.ndarray) and v.dtype.kind in "biufc":
            return ("ndarray", v.dtype.str, v.shape, v.tobytes())
        if isinstance(v, np.generic) and v.dtype.kind in "biufc":
            return ("numpy", v.dtype.str, v.tobytes())
    raise _Unkeyable(type(v).__name__)


def design(exp: Experiment, params: RobotParams, options: dict) -> tuple[Controller, dict]:
    """``exp.build(params, options)``, remembered for equal inputs (see the module notes).

    Parameters
    ----------
    exp : Experiment
        Whose ``build`` to call.
    params : RobotParams
        The design model (frozen: compared by value).
    options : dict
        Parsed design options.

    Returns
    -------
    (Controller, dict)
        A controller no run has touched and its JSON-ready design record (both
        fresh copies when remembered).
    """
    build = resolve(exp.build)
    try:
        key = (exp.id, build.__module__, build.__qualname__, _key(params.as_dict()),
               _key(dict(options)))
        hash(key)
    except (_Unkeyable, TypeError, AttributeError):
        with _LOCK:
            _STATS["unkeyable"] += 1
        return build(params, options)
    with _LOCK:
        kept = _CACHE.get(key)
        if kept is not None:
            _STATS["hits"] += 1
            _CACHE.move_to_end(key)
        else:
            _STATS["misses"] += 1
    if kept is not None:
        return copy.deepcopy(kept)
    ctrl, record = build(params, options)
    pristine = copy.deepcopy((ctrl, record))  # before any run changes ctrl
    with _LOCK:
        _CACHE[key] = pristine
        while len(_CACHE) > MAX_DESIGNS:
            _CACHE.popitem(last=False)
    return ctrl, record


def clear() -> None:
    """Forget every remembered design (and reset the counts)."""
    with _LOCK:
        _CACHE.clear()
        _STATS.update(hits=0, misses=0, unkeyable=0)


def info() -> dict[str, int]:
    """``hits``, ``misses``, ``unkeyable`` calls and the ``size`` of the memory."""
    return {**_STATS, "size": len(_CACHE)}
