"""The result of one simulated run, the same on every backend, and its CSV form."""

from __future__ import annotations

import csv
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["SimResult", "atomic_write_text"]


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (temporary file in the same folder, rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


@dataclass(frozen=True)
class SimResult:
    """A trajectory sampled at times ``t``.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times, s.
    x : ndarray, shape (N, 4)
        True state [θ1, θ2, θ̇1, θ̇2] (rad, rad/s); positions unwrapped.
    u : ndarray, shape (N, 2)
        Torque applied from each sample on, N·m.
    backend : str
        ``model``, ``physics`` or ``ros``.
    plant : str
        Name of the parameter set (or ``urdf``) the plant was simulated with.
    signals : dict[str, ndarray]
        Extra signals with first dimension N, e.g. ``q_d`` (N, 2), ``dq_d``,
        ``x_hat`` (N, 4), ``alpha_hat`` (N, 5), ``y`` (the measurement).
    status : str
        ``ok``, or why the run stopped early (e.g. ``diverged at t=3.1 s``).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    backend: str
    plant: str
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    status: str = "ok"
    meta: dict = field(default_factory=dict)

    @property
    def q(self) -> np.ndarray:
        """Joint positions, shape (N, 2), rad."""
        return self.x[:, :2]

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities, shape (N, 2), rad/s."""
        return self.x[:, 2:]

    @property
    def ok(self) -> bool:
        """True when the run reached its end without diverging."""
        return self.status == "ok"

    def columns(self) -> dict[str, np.ndarray]:
        """Every time series as a named 1-D column (for CSV and tables)."""
        cols = {"t": self.t}
        for i, nm in enumerate(("theta1", "theta2", "dtheta1", "dtheta2")):
            cols[nm] = self.x[:, i]
        cols["tau1"], cols["tau2"] = self.u[:, 0], self.u[:, 1]
        for key, val in self.signals.items():
            val = np.asarray(val)
            if val.ndim == 1:
                cols[key] = val
            else:
                for j in range(val.shape[1]):
                    cols[f"{key}{j + 1}"] = val[:, j]
        return cols

    def to_csv(self, path: str | Path) -> Path:
        """Write all columns as CSV (atomically); SI units, radians."""
        cols = self.columns()
        names = list(cols)
        data = np.column_stack([np.asarray(cols[n], dtype=float) for n in names])
        import io

        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(names)
        w.writerows([[f"{v:.9g}" for v in row] for row in data])
        return atomic_write_text(path, buf.getvalue())
