"""Find the runs in a folder ``rrbot run`` or ``rrbot lab`` wrote (standard library only).

``write_run`` leaves ``<out>/<experiment>/<backend>.json`` beside ``<backend>.csv``
(a user's controller one folder deeper). :func:`find_runs` accepts one of those
files, an experiment folder, or a whole output or lab folder, and returns every
run it holds, so the page can offer a picker.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import OptionError

__all__ = ["RunFile", "find_runs", "replay_command"]

#: how deep below the given folder runs are looked for (lab/exp/Class/backend.json)
MAX_DEPTH = 3


@dataclass(frozen=True)
class RunFile:
    """One run on disk: its JSON (the report) and CSV (the samples) beside it."""

    json_path: Path  # <backend>.json
    label: str  # experiment on backend (and the controller's folder when there is one)


def _as_run(path: Path, base: Path) -> RunFile | None:
    if path.suffix != ".json" or not path.with_suffix(".csv").is_file():
        return None
    try:
        rep = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(rep, dict) or "experiment" not in rep or "backend" not in rep:
        return None
    rel = path.parent.relative_to(base) if path.parent != base else Path()
    extra = [p for p in rel.parts if p != rep["experiment"]]
    who = f" ({'/'.join(extra)})" if extra else ""
    return RunFile(json_path=path, label=f"{rep['experiment']} on {rep['backend']}{who}")


def find_runs(where: str | Path) -> list[RunFile]:
    """Every run in ``where`` (a run's .json/.csv, an experiment folder or an output folder).

    Raises
    ------
    OptionError
        When ``where`` does not exist or holds no run (one line saying what would do).
    """
    p = Path(where)
    if not p.exists():
        raise OptionError(f"{where} does not exist; give a folder `rrbot run` or `rrbot lab` "
                          "wrote (e.g. rrbot-out/a2-lqr) or one of its <backend>.json files")
    if p.is_file():
        run = _as_run(p.with_suffix(".json"), p.parent)
        if run is None:
            raise OptionError(f"{where} is not a run's file: expected <backend>.json or "
                              "<backend>.csv as `rrbot run` writes them, side by side")
        return [run]
    runs: list[RunFile] = []
    for depth in range(MAX_DEPTH + 1):
        for f in sorted(p.glob("/".join(["*"] * depth + ["*.json"]))):
            run = _as_run(f, p)
            if run is not None:
                runs.append(run)
    if not runs:
        raise OptionError(f"{where} holds no run (no <backend>.json beside a <backend>.csv); "
                          "give a folder `rrbot run` or `rrbot lab` wrote")
    return runs


def replay_command(folder: str | Path) -> str:
    """The shell command that replays what was written in ``folder``."""
    import shlex

    return f"rrbot view {shlex.quote(str(folder))}"
