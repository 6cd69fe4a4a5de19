"""One process, one copy of each module: FMUs whose bundled code differs are refused.

Every insfmu FMU bundles its project code in ``resources/`` (the ``insfmu`` package, the
four family folders, pythonfmu and its slave script), and pythonfmu puts that folder on
``sys.path``. Python imports a module once per process: the first copy loaded — the
host's own (the master imports ``insfmu``) or the first FMU's — is the one every later
FMU runs, so a changed ``ImuSensor.fmu`` whose ``imu_fmu/imu_sensor.py`` differs from the
copy in ``Mount.fmu`` silently ran ``Mount.fmu``'s. Making each FMU run its own copy would
mean renaming every module per FMU; refusing is the honest and simple choice: before an
FMU is loaded, :func:`check` compares each bundled file with

* the same file of every FMU loaded in this process before (by SHA-256), and
* the file Python would take instead: that of the already imported package of the same
  name (``sys.modules``), e.g. the host's own ``insfmu``,

and refuses the FMU with a message naming both copies. The digests are computed when the
FMU is loaded (not at build time), so an FMU built by an older insfmu is checked too and
nothing can be stale. A rebuild from one source tree (``make fmus``) gives FMUs that agree.

Public: :func:`check`, :func:`bundled_files`, :class:`BundleError`.
"""
from __future__ import annotations

import hashlib
import sys
import zipfile
from functools import lru_cache
from pathlib import Path

RESOURCES = "resources/"
#: files of the resources that are not code shared through ``sys.modules``
NOT_SHARED = ("slavemodule.txt",)

#: bundled file (path inside ``resources/``) → (digest, the FMU that first brought it)
_REGISTERED: dict[str, tuple[str, Path]] = {}


class BundleError(ValueError):
    """An FMU whose bundled code differs from code this process already runs."""


def bundled_files(source: Path) -> dict[str, str]:
    """The files of ``source``'s ``resources/`` (path inside it → SHA-256), compiled
    caches and :data:`NOT_SHARED` left out."""
    source = Path(source).resolve()
    stat = source.stat()
    return _bundled_files(source, stat.st_mtime_ns, stat.st_size)


@lru_cache(maxsize=256)
def _bundled_files(source: Path, mtime_ns: int, size: int) -> dict[str, str]:
    with zipfile.ZipFile(source) as archive:
        return {name[len(RESOURCES):]: hashlib.sha256(archive.read(name)).hexdigest()
                for name in archive.namelist()
                if name.startswith(RESOURCES) and not name.endswith("/") and "__pycache__/" not in name
                and not name.endswith(".pyc") and name[len(RESOURCES):] not in NOT_SHARED}


@lru_cache(maxsize=4096)
def _loaded_digest(path: Path) -> str | None:
    """SHA-256 of the file of an imported module, read once per process: Python does not
    import a module again when its file changes, so the first reading stands for the
    code the process runs."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def _loaded_copy(inside: str) -> Path | None:
    """Where the process already has the file ``inside`` (a path inside resources/): in the
    folder of the imported top-level module or package of its first component; None if
    nothing of that name is imported."""
    parts = inside.split("/")
    top = parts[0][:-3] if len(parts) == 1 and parts[0].endswith(".py") else parts[0]
    module = sys.modules.get(top)
    file = getattr(module, "__file__", None)
    if not file:
        return None
    if len(parts) == 1:
        return Path(file)
    if Path(file).name != "__init__.py":
        return None  # a module of that name, not a package: the file is not shadowed by it
    return Path(file).parent.joinpath(*parts[1:])


def _differs_from_loaded(inside: str, digest: str) -> Path | None:
    """The loaded copy of ``inside`` if it differs from ``digest``. A file that the loaded
    package does not hold is no conflict: importing it fails, no other code runs (a slave
    script is bundled beside the package, not in it: the Trajectory FMU's
    ``trajectory_fmu/`` has no ``trajectory_slave.py``)."""
    loaded = _loaded_copy(inside)
    if loaded is None or not loaded.exists():
        return None
    return None if _loaded_digest(loaded) == digest else loaded


def check(sources: list[Path]) -> None:
    """Refuse (:class:`BundleError`) the first of ``sources`` that bundles a file which
    differs from the module this process has imported under that name, or from the copy
    of an FMU loaded before in this process or listed before it; if none is refused, the
    files of all are registered as loaded."""
    known = dict(_REGISTERED)
    for source in sources:
        files = bundled_files(source)
        for inside, digest in files.items():
            loaded = _differs_from_loaded(inside, digest)
            if loaded is not None:
                raise BundleError(
                    f"{source} bundles a copy of {inside} that differs from {loaded}, which this process has "
                    f"already imported and would run instead; rebuild the FMU from this source tree "
                    f"(make fmus) or run it in a process of its own")
            seen = known.setdefault(inside, (digest, Path(source)))
            if seen[0] != digest:
                raise BundleError(
                    f"{source} and {seen[1]} bundle different copies of {inside}: one process runs one copy "
                    f"of each module, so {source} would run {seen[1]}'s; rebuild both from one source tree "
                    f"(make fmus) or run them in separate processes")
    _REGISTERED.update(known)
