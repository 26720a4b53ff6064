"""gazebo_msgs for Python, generated at run time with genpy from the project's definitions.

Gazebo's ``gazebo_msgs`` is not packaged for Debian, so rrbot-lab carries the
definition files of the services its ROS node serves
(``rrbot_lab/ros/gazebo_msgs/srv/*.srv``, field for field those of
gazebo_ros_pkgs noetic-devel) and generates the Python classes from them with
genpy, the generator catkin uses. Identical fields give identical md5sums, so
a client built against a real Gazebo installation talks to the rrbot node
unchanged, and vice versa.

The generated package is written once into a cache folder
(``$RRBOT_CACHE_DIR``, else ``$XDG_CACHE_HOME/rrbot-lab``, else
``~/.cache/rrbot-lab``) under ``ros-msgs/``; add that folder to ``PYTHONPATH``
and any Python 3 with rospy (the system ``/usr/bin/python3`` on Debian) can
import it::

    $ eval "$(rrbot ros --print-env)"      # PYTHONPATH, ROS_MASTER_URI, ROS_IP
    $ /usr/bin/python3 -c 'from gazebo_msgs.srv import SetModelConfiguration'

or, without the CLI, ``export PYTHONPATH="$(python -m rrbot_lab.ros.msgs):$PYTHONPATH"``.
Inside rrbot-lab, :func:`import_gazebo_msgs` does the same for the running
process.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import shutil
import sys
import tempfile
from importlib import resources
from pathlib import Path
from types import ModuleType

__all__ = [
    "PACKAGE",
    "MsgGenerationError",
    "cache_root",
    "definition_dir",
    "definition_files",
    "definition_md5sums",
    "ensure_generated",
    "import_gazebo_msgs",
    "md5sums_of",
]

PACKAGE = "gazebo_msgs"
#: message packages the definitions may depend on, with their Debian share folders
_SEARCH_PACKAGES = ("std_msgs", "geometry_msgs", "sensor_msgs", "trajectory_msgs")
_SHARE = Path("/usr/share")


class MsgGenerationError(RuntimeError):
    """genpy/genmsg are missing or a definition file does not parse."""


def definition_dir() -> Path:
    """The project's gazebo_msgs folder (``package.xml``, ``srv/``, optional ``msg/``)."""
    return Path(str(resources.files("rrbot_lab") / "ros" / "gazebo_msgs"))


def definition_files(root: str | Path | None = None) -> dict[str, list[Path]]:
    """The ``.msg`` and ``.srv`` files under ``root`` (default :func:`definition_dir`).

    Returns
    -------
    dict
        ``{"msg": [paths], "srv": [paths]}``, each sorted by name.
    """
    root = Path(root) if root is not None else definition_dir()
    return {kind: sorted((root / kind).glob(f"*.{kind}")) for kind in ("msg", "srv")}


def cache_root() -> Path:
    """Where generated code lives: ``$RRBOT_CACHE_DIR`` / ``$XDG_CACHE_HOME/rrbot-lab`` / ~."""
    if os.environ.get("RRBOT_CACHE_DIR"):
        return Path(os.environ["RRBOT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "rrbot-lab"


def _genmsg():
    try:
        import genmsg
        import genmsg.msg_loader
        import genpy.generate_initpy
        import genpy.generator
    except ImportError as exc:
        raise MsgGenerationError(
            f"cannot generate gazebo_msgs: {exc.name or exc} is not importable; install Debian's "
            "python3-genpy (scripts/install-system-deps.sh) and link it into the venv "
            "(scripts/link-system-ros.sh)"
        ) from None
    return genmsg, genpy


def _search_path(root: Path) -> dict[str, list[str]]:
    """genmsg search path: our package plus the installed message packages it may use."""
    path = {PACKAGE: [str(root / "msg")]}
    for pkg in _SEARCH_PACKAGES:
        if (_SHARE / pkg / "msg").is_dir():
            path[pkg] = [str(_SHARE / pkg / "msg")]
    return path


def md5sums_of(root: str | Path, *, package: str = PACKAGE,
               names: list[str] | None = None) -> dict[str, str]:
    """md5sums genmsg computes for every definition under ``root`` (e.g. the reference copy).

    Parameters
    ----------
    root : path
        A package folder holding ``msg/`` and/or ``srv/``.
    package : str
        The package name the types belong to.
    names : list of str, optional
        Only these type names (e.g. ``["SetModelConfiguration"]``); default all.

    Returns
    -------
    dict
        ``{"gazebo_msgs/SetModelConfiguration": md5, ...}``.
    """
    genmsg, _ = _genmsg()
    root = Path(root)
    search = _search_path(root)
    search[package] = [str(root / "msg")]
    ctx = genmsg.msg_loader.MsgContext.create_default()
    out: dict[str, str] = {}
    files = definition_files(root)
    for kind, loader in (("msg", genmsg.msg_loader.load_msg_from_file),
                         ("srv", genmsg.msg_loader.load_srv_from_file)):
        for f in files[kind]:
            if names is not None and f.stem not in names:
                continue
            full = f"{package}/{f.stem}"
            try:
                spec = loader(ctx, str(f), full)
                genmsg.msg_loader.load_depends(ctx, spec, search)
                out[full] = genmsg.compute_md5(ctx, spec)
            except Exception as exc:  # genmsg raises several unrelated types
                raise MsgGenerationError(f"{f}: {exc}") from None
    return out


def definition_md5sums() -> dict[str, str]:
    """md5sums of the project's own definitions (what the generated classes carry)."""
    return md5sums_of(definition_dir())


def _fingerprint(root: Path) -> str:
    """Hash of the definition files and the genpy version (a change regenerates)."""
    _, genpy = _genmsg()
    h = hashlib.sha256(getattr(genpy, "__version__", "genpy").encode())
    files = definition_files(root)
    for f in [*files["msg"], *files["srv"]]:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _generate(root: Path, dest: Path) -> None:
    """Write package ``gazebo_msgs`` (``msg``, ``srv`` subpackages) into ``dest``."""
    _, genpy = _genmsg()
    search = _search_path(root)
    files = definition_files(root)
    pkg_dir = dest / PACKAGE
    for kind, gen in (("msg", genpy.generator.MsgGenerator()),
                      ("srv", genpy.generator.SrvGenerator())):
        out = pkg_dir / kind
        out.mkdir(parents=True, exist_ok=True)
        if files[kind]:
            # genpy prints its own diagnostics to stderr and returns nonzero
            if gen.generate_messages(PACKAGE, [str(f) for f in files[kind]], str(out), search):
                raise MsgGenerationError(f"genpy failed on {root / kind} (see the message above)")
        genpy.generate_initpy.write_modules(str(out))
    (pkg_dir / "__init__.py").write_text("")


def ensure_generated(*, root: str | Path | None = None, cache: str | Path | None = None) -> Path:
    """Generate gazebo_msgs into the cache if not there yet; return the folder for sys.path.

    The package is written to a fresh folder named after a hash of the
    definitions, then published by atomically replacing the symlink
    ``<cache>/ros-msgs/gazebo_msgs``, so concurrent processes never see a
    half-written package and ``<cache>/ros-msgs`` stays a stable PYTHONPATH
    entry.

    Parameters
    ----------
    root : path, optional
        Definition folder (default: the project's, :func:`definition_dir`).
    cache : path, optional
        Cache folder (default :func:`cache_root`).

    Returns
    -------
    Path
        The folder to put on ``PYTHONPATH`` (it contains ``gazebo_msgs/``).

    Raises
    ------
    MsgGenerationError
        If genpy is missing or a definition does not parse.
    """
    root = Path(root) if root is not None else definition_dir()
    base = (Path(cache) if cache is not None else cache_root()) / "ros-msgs"
    tag = f".{PACKAGE}-{_fingerprint(root)}"
    link = base / PACKAGE
    if link.is_symlink() and os.readlink(link) == tag and (base / tag / "__init__.py").exists():
        return base
    base.mkdir(parents=True, exist_ok=True)
    if not (base / tag / "__init__.py").exists():
        tmp = Path(tempfile.mkdtemp(dir=base, prefix=".gen-"))
        try:
            _generate(root, tmp)
            try:
                os.rename(tmp / PACKAGE, base / tag)
            except OSError:
                if not (base / tag / "__init__.py").exists():  # not a concurrent winner
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    if link.exists() and not link.is_symlink():
        raise MsgGenerationError(f"{link} exists and is not rrbot-lab's symlink; remove it")
    new = base / f".link-{os.getpid()}"
    new.unlink(missing_ok=True)
    os.symlink(tag, new)
    os.replace(new, link)
    return base


def import_gazebo_msgs() -> tuple[ModuleType, ModuleType]:
    """Generate if needed, put the cache on ``sys.path`` and import gazebo_msgs.

    Returns
    -------
    (module, module)
        ``gazebo_msgs.msg`` and ``gazebo_msgs.srv``.
    """
    path = str(ensure_generated())
    if path not in sys.path:
        sys.path.insert(0, path)
    importlib.invalidate_caches()
    return importlib.import_module(f"{PACKAGE}.msg"), importlib.import_module(f"{PACKAGE}.srv")


def main(argv: list[str] | None = None) -> int:
    """``python -m rrbot_lab.ros.msgs``: generate and print the PYTHONPATH entry."""
    try:
        print(ensure_generated())
    except MsgGenerationError as exc:
        print(f"rrbot_lab.ros.msgs: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
