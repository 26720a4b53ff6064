"""The grader's wire format between rrbot-lab and a sandboxed student's controller.

One JSON object per line in each direction (UTF-8, ``NaN`` and ``Infinity``
allowed as Python's :mod:`json` writes them). The trusted process
(:mod:`.remote`) sends requests, the child (:mod:`.host`) answers each with
the same ``id``:

================================================  =================================================
request                                            answer
================================================  =================================================
(none: the child speaks first)                     ``{"ready": true}``
``{"id", "op": "new", "spec", "params",            ``{"id", "ok": {"class", "measures",
"options"}``                                       "needs_acceleration", "advance", "signals"}}``
``{"id", "op": "reset", "y0"}``                    ``{"id", "state": [...]}``
``{"id", "op": "advance", "t", "y", "u", "dt"}``   ``{"id", "state": [...]}``
``{"id", "op": "output", "t", "y", "z"}``          ``{"id", "u": [u1, u2], "signals": {...}}``
``{"id", "op": "call", "module", "function",       ``{"id", "value": nested lists of numbers}``
"args", "index"}``
``{"id", "op": "new_many", "spec", "params",       as ``new``, with ``"n"``: n instances, one
"options", "n"}``                                  per test robot of a batch
``{"id", "op": "reset_many", "y0": [...]×n,       ``{"id", "each": {i: answer of the single op},
"which": [i…]}``; ``advance_many`` (``t``, ``y``,  "faults": {i: fault}}`` for every robot
``u``, ``dt``, ``which``); ``output_many``         ``i`` in ``which`` (one line for all of them
(``t``, ``y``, ``z``, ``which``)                   instead of one round trip per robot)
================================================  =================================================

A request the student's code cannot serve is answered ``{"id", "error":
ONE_LINE}`` (``new``, ``call``: a missing class, an import or constructor
failure) or ``{"id", "fault": {"status", "kind", "method", "type", "where"}}``
(the controller raised, or returned something that is not two finite torques,
during a run). Nothing the child sends is ever evaluated: the trusted side
reads numbers and short strings out of it and checks their types and sizes
(:func:`decode`, the validators in :mod:`.remote`).
"""

from __future__ import annotations

import json
import math

__all__ = ["MAX_LINE", "MAX_STATE", "decode", "encode", "finite_list", "number_list"]

#: the longest line either side accepts, characters (a longer answer is garbage)
MAX_LINE = 1 << 20
#: the longest internal state a controller may keep (numbers)
MAX_STATE = 4096


def encode(message: dict) -> str:
    """One line of JSON (no newline inside)."""
    return json.dumps(message, allow_nan=True, separators=(",", ":"))


def decode(line: str | None) -> dict | None:
    """The object a line holds, or None for anything else (too long, not JSON, not an object)."""
    if line is None or len(line) > MAX_LINE:
        return None
    try:
        obj = json.loads(line)
    except (ValueError, RecursionError):
        return None
    return obj if isinstance(obj, dict) else None


def number_list(value, *, max_len: int = MAX_STATE) -> list[float] | None:
    """``value`` as a flat list of floats (NaN/inf kept), or None if it is anything else."""
    if not isinstance(value, list) or len(value) > max_len:
        return None
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return None
        out.append(float(v))
    return out


def finite_list(value, *, n: int | None = None, max_len: int = MAX_STATE) -> list[float] | None:
    """As :func:`number_list`, but every value finite (and exactly ``n`` of them if given)."""
    out = number_list(value, max_len=max_len)
    if out is None or (n is not None and len(out) != n):
        return None
    return out if all(math.isfinite(v) for v in out) else None
