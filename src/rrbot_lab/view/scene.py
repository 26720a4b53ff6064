"""The robot the page draws, read from the project's URDF (links, joints, visuals, materials).

Nothing here is typed a second time: the page builds its 3D scene from this
dictionary, which :func:`urdf_scene` parses from ``assets/rrbot.urdf`` at run
time (standard library only, so the view starts fast).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

__all__ = ["urdf_scene"]


def _floats(text: str | None, n: int, default: float = 0.0) -> list[float]:
    if text is None:
        return [default] * n
    vals = [float(v) for v in text.split()]
    if len(vals) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return vals


def _origin(el: ET.Element | None) -> dict[str, list[float]]:
    o = None if el is None else el.find("origin")
    return {"xyz": _floats(None if o is None else o.get("xyz"), 3),
            "rpy": _floats(None if o is None else o.get("rpy"), 3)}


def _geometry(el: ET.Element) -> dict | None:
    g = el.find("geometry")
    if g is None:
        return None
    if (b := g.find("box")) is not None:
        return {"type": "box", "size": _floats(b.get("size"), 3)}
    if (c := g.find("cylinder")) is not None:
        return {"type": "cylinder", "radius": float(c.get("radius")),
                "length": float(c.get("length"))}
    if (s := g.find("sphere")) is not None:
        return {"type": "sphere", "radius": float(s.get("radius"))}
    return None  # meshes: not drawn (the project's URDF has none)


def urdf_scene(path: str | Path | None = None) -> dict:
    """The URDF as a JSON-ready scene description.

    Parameters
    ----------
    path : str or Path, optional
        A URDF file; default the project's ``assets/rrbot.urdf``.

    Returns
    -------
    dict
        ``root`` (the link no joint moves), ``links`` {name: [visual, …]} where a
        visual is ``{"origin": {"xyz", "rpy"}, "geometry": {...}, "rgba": [r, g, b, a]}``
        (m, rad), and ``joints`` [{``name``, ``type``, ``parent``, ``child``,
        ``origin``, ``axis``}] in file order.
    """
    if path is None:
        from importlib import resources

        path = Path(str(resources.files("rrbot_lab") / "assets" / "rrbot.urdf"))
    root = ET.parse(path).getroot()
    colors = {m.get("name"): _floats(m.find("color").get("rgba"), 4, 1.0)
              for m in root.findall("material") if m.find("color") is not None}
    links: dict[str, list[dict]] = {}
    for link in root.findall("link"):
        visuals = []
        for v in link.findall("visual"):
            geom = _geometry(v)
            if geom is None:
                continue
            mat = v.find("material")
            rgba = [0.6, 0.6, 0.6, 1.0]
            if mat is not None:
                col = mat.find("color")
                rgba = _floats(col.get("rgba"), 4, 1.0) if col is not None else \
                    colors.get(mat.get("name"), rgba)
            visuals.append({"origin": _origin(v), "geometry": geom, "rgba": rgba})
        links[link.get("name")] = visuals
    joints = []
    for j in root.findall("joint"):
        axis = j.find("axis")
        joints.append({"name": j.get("name"), "type": j.get("type"),
                       "parent": j.find("parent").get("link"),
                       "child": j.find("child").get("link"), "origin": _origin(j),
                       "axis": _floats(None if axis is None else axis.get("xyz"), 3)
                       if axis is not None else [1.0, 0.0, 0.0]})
    children = {j["child"] for j in joints}
    roots = [name for name in links if name not in children]
    return {"name": root.get("name"), "root": roots[0] if roots else None,
            "links": links, "joints": joints}
