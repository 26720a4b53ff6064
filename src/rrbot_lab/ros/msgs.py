"""gazebo_msgs and controller_manager_msgs for Python, generated at run time with genpy.

Neither Gazebo's ``gazebo_msgs`` nor ros_control's ``controller_manager_msgs``
is packaged for Debian, so rrbot-lab carries their definition files
(``rrbot_lab/ros/gazebo_msgs/{msg,srv}``, field for field gazebo_ros_pkgs
noetic-devel, all but ``SetJointTrajectory`` whose ``trajectory_msgs`` Debian
lacks; ``rrbot_lab/ros/controller_manager_msgs/{msg,srv}``, ros_control
noetic-devel) and generates the Python classes from them with genpy, the
generator catkin uses. Identical fields give identical md5sums, so a client
built against a real Gazebo / ros_control installation talks to the rrbot node
unchanged, and vice versa. Each package folder holds its ``package.xml``, so
``ROS_PACKAGE_PATH=<rrbot_lab/ros>`` (:func:`packages_root`) lets ``rosmsg
show`` / ``rossrv show`` find the definitions.

The generated packages are written once into a cache folder
(``$RRBOT_CACHE_DIR``, else ``$XDG_CACHE_HOME/rrbot-lab``, else
``~/.cache/rrbot-lab``) under ``ros-msgs/``; add that folder to ``PYTHONPATH``
and any Python 3 with rospy (the system ``/usr/bin/python3`` on Debian) can
import them::

    $ eval "$(rrbot ros --print-env)"      # PYTHONPATH, ROS_PACKAGE_PATH, ROS_MASTER_URI, ROS_IP
    $ /usr/bin/python3 -c 'from gazebo_msgs.msg import LinkStates'

or, without the CLI, ``export PYTHONPATH="$(python -m rrbot_lab.ros.msgs):$PYTHONPATH"``.
Inside rrbot-lab, :func:`import_gazebo_msgs` / :func:`import_package` do the
same for the running process.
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
    "PACKAGES",
    "MsgGenerationError",
    "cache_root",
    "definition_dir",
    "definition_files",
    "definition_md5sums",
    "ensure_generated",
    "import_controller_manager_msgs",
    "import_gazebo_msgs",
    "import_package",
    "md5sums_of",
    "packages_root",
]

PACKAGE = "gazebo_msgs"
#: every message package rrbot-lab generates (folders beside this module)
PACKAGES = ("gazebo_msgs", "controller_manager_msgs")
#: message packages the definitions may depend on, with their Debian share folders
_SEARCH_PACKAGES = ("std_msgs", "geometry_msgs", "sensor_msgs", "trajectory_msgs")
_SHARE = Path("/usr/share")


class MsgGenerationError(RuntimeError):
    """genpy/genmsg are missing or a definition file does not parse."""


def packages_root() -> Path:
    """The folder holding the shipped package folders (an entry for ``ROS_PACKAGE_PATH``)."""
    return Path(str(resources.files("rrbot_lab") / "ros"))


def definition_dir(package: str = PACKAGE) -> Path:
    """A shipped package folder (``package.xml``, ``msg/``, ``srv/``), default gazebo_msgs."""
    if package not in PACKAGES:
        raise MsgGenerationError(f"unknown message package {package!r}; rrbot-lab ships "
                                 f"{', '.join(PACKAGES)}")
    return packages_root() / package


def definition_files(root: str | Path | None = None) -> dict[str, list[Path]]:
    """The ``.msg`` and ``.srv`` files under ``root`` (default gazebo_msgs' folder).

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
            f"cannot generate ROS messages: {exc.name or exc} is not importable; install "
            "Debian's python3-genpy (scripts/install-system-deps.sh) and link it into the venv "
            "(scripts/link-system-ros.sh)"
        ) from None
    return genmsg, genpy


def _search_path(root: Path, package: str) -> dict[str, list[str]]:
    """genmsg search path: the package itself plus the installed message packages."""
    path = {package: [str(root / "msg")]}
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
    search = _search_path(root, package)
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


def definition_md5sums(package: str | None = None) -> dict[str, str]:
    """md5sums of the shipped definitions (what the generated classes carry); all packages
    unless ``package`` names one."""
    out: dict[str, str] = {}
    for pkg in (package,) if package else PACKAGES:
        out.update(md5sums_of(definition_dir(pkg), package=pkg))
    return out


def _fingerprint(root: Path) -> str:
    """Hash of the definition files and the genpy version (a change regenerates)."""
    _, genpy = _genmsg()
    h = hashlib.sha256(getattr(genpy, "__version__", "genpy").encode())
    files = definition_files(root)
    for f in [*files["msg"], *files["srv"]]:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _generate(root: Path, dest: Path, package: str) -> None:
    """Write Python package ``package`` (``msg``, ``srv`` subpackages) into ``dest``."""
    _, genpy = _genmsg()
    search = _search_path(root, package)
    files = definition_files(root)
    pkg_dir = dest / package
    for kind, gen in (("msg", genpy.generator.MsgGenerator()),
                      ("srv", genpy.generator.SrvGenerator())):
        out = pkg_dir / kind
        out.mkdir(parents=True, exist_ok=True)
        if files[kind]:
            # genpy prints its own diagnostics to stderr and returns nonzero
            if gen.generate_messages(package, [str(f) for f in files[kind]], str(out), search):
                raise MsgGenerationError(f"genpy failed on {root / kind} (see the message above)")
        genpy.generate_initpy.write_modules(str(out))
    (pkg_dir / "__init__.py").write_text("")


def _ensure_one(root: Path, base: Path, package: str) -> None:
    tag = f".{package}-{_fingerprint(root)}"
    link = base / package
    if link.is_symlink() and os.readlink(link) == tag and (base / tag / "__init__.py").exists():
        return
    base.mkdir(parents=True, exist_ok=True)
    if not (base / tag / "__init__.py").exists():
        tmp = Path(tempfile.mkdtemp(dir=base, prefix=".gen-"))
        try:
            _generate(root, tmp, package)
            try:
                os.rename(tmp / package, base / tag)
            except OSError:
                if not (base / tag / "__init__.py").exists():  # not a concurrent winner
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    if link.exists() and not link.is_symlink():
        raise MsgGenerationError(f"{link} exists and is not rrbot-lab's symlink; remove it")
    new = base / f".link-{package}-{os.getpid()}"
    new.unlink(missing_ok=True)
    os.symlink(tag, new)
    os.replace(new, link)


def ensure_generated(*, root: str | Path | None = None, cache: str | Path | None = None) -> Path:
    """Generate every shipped package into the cache if not there yet; the folder for sys.path.

    Each package is written to a fresh folder named after a hash of its
    definitions, then published by atomically replacing the symlink
    ``<cache>/ros-msgs/<package>``, so concurrent processes never see a
    half-written package and ``<cache>/ros-msgs`` stays a stable PYTHONPATH
    entry.

    Parameters
    ----------
    root : path, optional
        A folder holding the package folders (default :func:`packages_root`);
        packages missing there are skipped.
    cache : path, optional
        Cache folder (default :func:`cache_root`).

    Returns
    -------
    Path
        The folder to put on ``PYTHONPATH`` (it contains ``gazebo_msgs/``,
        ``controller_manager_msgs/``).

    Raises
    ------
    MsgGenerationError
        If genpy is missing or a definition does not parse.
    """
    top = Path(root) if root is not None else packages_root()
    base = (Path(cache) if cache is not None else cache_root()) / "ros-msgs"
    for package in PACKAGES:
        if (top / package).is_dir():
            _ensure_one(top / package, base, package)
    return base


def import_package(package: str) -> tuple[ModuleType, ModuleType]:
    """Generate if needed, put the cache on ``sys.path`` and import ``package``.

    Returns
    -------
    (module, module)
        ``<package>.msg`` and ``<package>.srv``.
    """
    if package not in PACKAGES:
        raise MsgGenerationError(f"unknown message package {package!r}; rrbot-lab ships "
                                 f"{', '.join(PACKAGES)}")
    path = str(ensure_generated())
    if path not in sys.path:
        sys.path.insert(0, path)
    importlib.invalidate_caches()
    return importlib.import_module(f"{package}.msg"), importlib.import_module(f"{package}.srv")


def import_gazebo_msgs() -> tuple[ModuleType, ModuleType]:
    """``gazebo_msgs.msg`` and ``gazebo_msgs.srv`` (see :func:`import_package`)."""
    return import_package("gazebo_msgs")


def import_controller_manager_msgs() -> tuple[ModuleType, ModuleType]:
    """``controller_manager_msgs.msg`` and ``.srv`` (see :func:`import_package`)."""
    return import_package("controller_manager_msgs")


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
