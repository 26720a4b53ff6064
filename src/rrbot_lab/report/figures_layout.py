"""One layout per figure kind: constrained layout runs once, later figures reuse it.

Constrained layout is a large part of drawing a figure (it measures every
axes' ticks, tick labels and labels twice and solves for the axes' positions),
and the lab draws the same kinds of figure over and over: the same grid of
panels, the same figure size, labels, titles and legends, only other data (so
other tick labels). :func:`apply` looks a figure's *kind* up (:func:`kind_key`:
figure size and dpi, every axes' cell in its grid, which titles and labels it
has, its scales, the figure's suptitle and outside legends) and, if a figure of
that kind was laid out before (in this process or an earlier one, see below),
puts the axes (and the suptitle) where that layout put them instead of running
the layout engine.

The reused layout is checked after the draw (:func:`layout_problems`): every
axes' tight box (tick labels, labels, title, legend) and every figure-level
text inside the figure, and no two of them overlapping. A figure that fails
(wider tick labels than the first of its kind, say) is laid out by constrained
layout after all and drawn again, and its kind keeps the part of each axes'
rectangle the two layouts share (room for both figures' labels).
So nothing is clipped or overlaps, which ``tests/test_figures.py`` checks on
real figures, and data are drawn as they were (same axes, limits, ticks).

The layouts are also kept on disk (:func:`store_path`, in the model cache, one
file per matplotlib version) and read by the first figure of a process, so a
single ``rrbot run`` and every lab worker start with the kinds already laid out;
a layout read there is checked like any other.
"""

from __future__ import annotations

import contextlib
import json
import threading
from collections.abc import Iterator
from pathlib import Path

__all__ = ["apply", "forget", "kind_key", "layout_problems", "per_figure_layout", "remember",
           "stats", "store_path"]

#: kind (its key as JSON) -> {"axes": [position bounds (figure fraction)],
#: "suptitle": (x, y) or None}
_TEMPLATES: dict[str, dict] = {}
_lock = threading.Lock()
_state = {"on": True, "read": False}
#: this process's figures: reused a layout / laid out by their engine and kept (the first
#: of a kind, or after failing the check) / of those, after failing the check
_stats = {"reused": 0, "laid_out": 0, "refit": 0}
#: pixels two boxes may share, or a box may stick out of the figure, before it counts
TOLERANCE_PX = 0.5


def stats() -> dict[str, int]:
    """How many figures reused a layout, were laid out, or failed the check (a copy)."""
    return dict(_stats)


def forget() -> None:
    """Drop every remembered layout, here and on disk (each kind is laid out afresh)."""
    with _lock:
        _TEMPLATES.clear()
        _state["read"] = True
        store_path().unlink(missing_ok=True)


def store_path() -> Path:
    """The file the layouts are kept in: ``<model cache>/figure-layouts-mpl<version>.json``."""
    import matplotlib

    from ..model.codegen import cache_dir

    return cache_dir() / f"figure-layouts-mpl{matplotlib.__version__}.json"


def _json_key(key: tuple) -> str:
    return json.dumps(key, default=lambda o: o.item())  # NumPy scalars as Python numbers


def _read_store() -> dict:
    try:
        data = json.loads(store_path().read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _load_store() -> None:
    """Add the layouts kept on disk to this process's (once; those learned here win)."""
    if _state["read"]:
        return
    _state["read"] = True
    for k, tpl in _read_store().items():
        if isinstance(tpl, dict) and isinstance(tpl.get("axes"), list):
            _TEMPLATES.setdefault(k, {"axes": [tuple(b) for b in tpl["axes"]],
                                      "suptitle": None if tpl.get("suptitle") is None
                                      else tuple(tpl["suptitle"])})


def _write_store(key: str, tpl: dict) -> None:
    from ..sim.result import atomic_write_text

    data = _read_store()  # another process may have added kinds since this one read them
    data[key] = tpl
    try:
        atomic_write_text(store_path(), json.dumps(data, default=lambda o: o.item()))
    except OSError:  # a read-only cache: layouts are then kept in this process only
        pass


@contextlib.contextmanager
def per_figure_layout() -> Iterator[None]:
    """Within this block every figure runs its own layout engine (as ``savefig`` does)."""
    before = _state["on"]
    _state["on"] = False
    try:
        yield
    finally:
        _state["on"] = before


def _text_key(t) -> tuple:
    return (bool(t.get_text()), t.get_fontsize(), t.get_fontweight(), t.get_rotation())


def kind_key(fig) -> tuple | None:
    """What a figure's constrained layout depends on, apart from the tick labels' text.

    Returns ``None`` for figures whose layout is not reused: no constrained
    layout engine, an axes outside a grid (a colorbar, an inset), subfigures,
    ``supxlabel``/``supylabel``.
    """
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    engine = fig.get_layout_engine()
    if not isinstance(engine, ConstrainedLayoutEngine) or not fig.axes or fig.subfigs:
        return None
    if getattr(fig, "_supxlabel", None) is not None or getattr(fig, "_supylabel", None) is not None:
        return None
    axes = []
    for ax in fig.axes:
        ss = ax.get_subplotspec()
        if ss is None or not ax.get_in_layout():
            return None
        grid = ss.get_gridspec()
        axes.append((
            grid.nrows, grid.ncols, tuple(grid.get_width_ratios() or ()),
            tuple(grid.get_height_ratios() or ()), ss.rowspan.start, ss.rowspan.stop,
            ss.colspan.start, ss.colspan.stop, ax.get_xscale(), ax.get_yscale(),
            _text_key(ax.xaxis.label), _text_key(ax.yaxis.label),
            ax.xaxis.get_label_position(), ax.yaxis.get_label_position(),
            *(_text_key(t) for t in (ax.title, ax._left_title, ax._right_title)),
            ax.get_aspect(), ax.get_adjustable(),
        ))
    sup = fig._suptitle
    legends = tuple((getattr(lg, "_outside_loc", None), lg._loc, lg._ncols, len(lg.texts))
                    for lg in fig.legends)
    return (tuple(fig.get_size_inches()), float(fig.dpi), tuple(engine.get().items()),
            tuple(axes), None if sup is None else _text_key(sup), legends)


def apply(fig) -> str | None:
    """Lay ``fig`` out as the last figure of its kind was, and switch its layout engine off.

    Returns the kind's key (as JSON) if a layout was reused (check it with
    :func:`layout_problems` after the draw), ``None`` if ``fig`` must be laid out by
    its own engine.
    """
    if not _state["on"]:
        return None
    try:
        key = kind_key(fig)
    except AttributeError:  # another matplotlib's internals: every figure gets its own layout
        return None
    if key is None:
        return None
    key = _json_key(key)
    with _lock:
        _load_store()
        tpl = _TEMPLATES.get(key)
    if tpl is None or len(tpl["axes"]) != len(fig.axes):
        return None
    for ax, bounds in zip(fig.axes, tpl["axes"], strict=True):
        ax.set_position(bounds, which="both")
        ax.set_in_layout(True)  # set_position takes it out of the layout (as a fallback needs)
    if tpl["suptitle"] is not None and fig._suptitle is not None:
        fig._suptitle.set_position(tpl["suptitle"])
    fig.set_layout_engine("none")
    return key


def _intersection(a: tuple, b: tuple) -> tuple:
    """The part two axes rectangles ``(x0, y0, width, height)`` share (figure fractions)."""
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    return (x0, y0, max(x1 - x0, 0.0), max(y1 - y0, 0.0))


def remember(fig, key: str | None = None, *, merge: bool = False) -> bool:
    """Keep ``fig``'s layout (just computed by its engine) as the one its kind reuses.

    With ``merge`` (``fig`` did not fit its kind's layout), each axes keeps the part
    of its rectangle that the kind's layout and ``fig``'s share: margins wide enough
    for both figures' labels, so figures alternating between the two both fit next
    time (every use is checked anyway). Returns whether it was kept (not inside
    :func:`per_figure_layout`, and a kind whose layout is reused: see :func:`kind_key`).
    """
    if not _state["on"]:
        return False
    if key is None:
        try:
            raw = kind_key(fig)
        except AttributeError:
            return False
        if raw is None:
            return False
        key = _json_key(raw)
    tpl = {"axes": [tuple(float(v) for v in ax.get_position(original=False).bounds)
                    for ax in fig.axes],
           "suptitle": None if fig._suptitle is None
           else tuple(float(v) for v in fig._suptitle.get_position())}
    with _lock:
        old = _TEMPLATES.get(key)
        if merge and old is not None and len(old["axes"]) == len(tpl["axes"]):
            tpl["axes"] = [_intersection(a, b) for a, b in zip(old["axes"], tpl["axes"],
                                                                strict=True)]
        _TEMPLATES[key] = tpl
        _write_store(key, tpl)
    return True


def _axis_texts(axis) -> list:
    """The texts an axis drew: tick labels, offset text, label (as ``Axis.get_tightbbox``)."""
    texts = [lab for tick in axis._update_ticks() for lab in (tick.label1, tick.label2)
             if lab.get_visible() and lab.get_text()]
    return texts + [t for t in (axis.offsetText, axis.label)
                    if t.get_visible() and t.get_text()]


def _tight_box(ax, renderer):
    """``ax.get_tightbbox(renderer)`` of an axes as drawn, for less work.

    The union of the axes' box, its spines (with their tick marks), its axes' drawn
    texts, titles and legend, each where
    the draw put it (``get_tightbbox`` re-runs label placement, measuring the
    tick labels of every axes sharing an axis again).
    """
    from matplotlib.transforms import Bbox

    arts = [*_axis_texts(ax.xaxis), *_axis_texts(ax.yaxis),
            *(t for t in (ax.title, ax._left_title, ax._right_title)
              if t.get_visible() and t.get_text())]
    boxes = [ax.bbox, *(a.get_window_extent(renderer) for a in arts),  # spines: with ticks
             *(sp.get_window_extent(renderer) for sp in ax.spines.values() if sp.get_visible())]
    if ax.legend_ is not None and ax.legend_.get_visible():
        boxes.append(ax.legend_.get_window_extent(renderer))
    return Bbox.union([b for b in boxes if b._is_finite()])


def _boxes(fig, renderer) -> list[tuple[str, object]]:
    out = [(f"axes {i}", _tight_box(ax, renderer)) for i, ax in enumerate(fig.axes)]
    texts = [("suptitle", fig._suptitle)] if fig._suptitle is not None else []
    texts += [(f"legend {i}", lg) for i, lg in enumerate(fig.legends)]
    for name, art in texts:
        if art.get_visible():
            out.append((name, art.get_window_extent(renderer)))
    return [(n, b) for n, b in out if b is not None and b.width > 0 and b.height > 0]


def layout_problems(fig, renderer=None) -> list[str]:
    """What is clipped or overlaps in ``fig`` as drawn: empty if nothing.

    Every axes' tight box (ticks, tick labels, axis labels, title, legend), the
    suptitle and every figure legend must lie inside the figure, and no two of
    them may overlap (by more than :data:`TOLERANCE_PX`).

    Parameters
    ----------
    fig : Figure
        A figure that has been drawn.
    renderer : RendererBase, optional
        The renderer it was drawn with (default: its canvas's).

    Returns
    -------
    list of str
        One line per problem ("axes 1 overlaps axes 0", "suptitle outside the figure").
    """
    if renderer is None:
        renderer = fig.canvas.get_renderer()
    boxes = _boxes(fig, renderer)
    w, h = fig.bbox.width, fig.bbox.height
    tol = TOLERANCE_PX
    bad = [f"{n} outside the figure" for n, b in boxes
           if b.x0 < -tol or b.y0 < -tol or b.x1 > w + tol or b.y1 > h + tol]
    for i, (na, a) in enumerate(boxes):
        for nb, b in boxes[i + 1:]:
            if (min(a.x1, b.x1) - max(a.x0, b.x0) > tol
                    and min(a.y1, b.y1) - max(a.y0, b.y0) > tol):
                bad.append(f"{na} overlaps {nb}")
    return bad


def _count(what: str) -> None:
    with _lock:
        _stats[what] += 1
