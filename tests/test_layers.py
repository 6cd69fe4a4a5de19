"""The package's layers (insfmu/__init__.py): every module imports only from its own layer
or those below it, found from the source's import statements (at any depth: an import
inside a function counts), so a new arrow that runs back up fails here."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BLOCKS = ("trajectory_fmu", "imu_fmu", "nav_fmu", "gnss_fmu")
#: bottom to top; a module may import its own layer and those before it
LAYERS = ("insfmu.numerics", "insfmu.physics", "insfmu.fmi", "blocks", "insfmu.cosim", "insfmu.study", "insfmu.cli")


def layer(module: str) -> str | None:
    """The layer of a dotted module name of this repository (None: not ours, or the
    package ``insfmu`` itself, which only holds ``__version__``)."""
    top = module.split(".")[0]
    if top in BLOCKS:
        return "blocks"
    if top != "insfmu" or module == "insfmu":
        return None
    return ".".join(module.split(".")[:2])


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def statements(source: str, module: str, is_package: bool = False) -> list[tuple[str, list[str]]]:
    """Each import of the code ``source`` of ``module``: (the module it imports, absolute,
    relative imports resolved; the names taken from it by ``from M import …``)."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1] + ([base] if base else []))
            found.append((base, [alias.name for alias in node.names]))
    return found


def imported(source: str, module: str, is_package: bool = False) -> set[str]:
    """Every module that the code ``source`` of ``module`` imports, or may import by
    ``from pkg import module``."""
    return {name for base, names in statements(source, module, is_package)
            for name in (base, *(f"{base}.{n}" for n in names))}


def upward(source: str, module: str, is_package: bool = False) -> list[str]:
    """The modules of higher layers than ``module``'s that ``source`` imports."""
    own = layer(module)
    return sorted(name for name in imported(source, module, is_package)
                  if (other := layer(name)) in LAYERS and LAYERS.index(other) > LAYERS.index(own))


SOURCES = sorted(p for top in ("insfmu", *BLOCKS) for p in (ROOT / top).rglob("*.py"))


def test_the_layers_cover_the_package():
    """Every module of insfmu belongs to a layer (a new subpackage must be placed)."""
    unplaced = [module_name(p) for p in SOURCES
                if layer(module_name(p)) not in LAYERS and module_name(p) != "insfmu"]
    assert unplaced == []


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_run_only_downward(path):
    module = module_name(path)
    if layer(module) is None:
        return
    found = upward(path.read_text(), module, path.name == "__init__.py")
    assert found == [], f"{module} ({layer(module)}) imports from a higher layer: {found}"


def _exists(module: str) -> bool:
    path = ROOT.joinpath(*module.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imported_modules(source: str, module: str, is_package: bool = False) -> set[str]:
    """The modules of ours that ``source`` imports from (``from M import …``, ``import M``):
    each must exist."""
    return {base for base, _ in statements(source, module, is_package) if base.split(".")[0] in ("insfmu", *BLOCKS)}


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imported_modules_of_the_project_exist(path):
    """An import from a module of ours names one that exists: a relative import left by a
    move (``from .earth import …`` in the study) fails only when it runs."""
    missing = sorted(name for name in imported_modules(path.read_text(), module_name(path), path.name == "__init__.py")
                     if not _exists(name))
    assert missing == [], f"{module_name(path)} imports modules that do not exist: {missing}"


def test_the_check_finds_upward_imports():
    """The checker itself, on made-up sources: an import of the study hidden in a function
    of the physics, and a relative import of the CLI from the study, are both found; a
    block's import of the physics is not."""
    hidden = "import numpy\n\ndef f():\n    from insfmu.study import analysis\n"
    assert upward(hidden, "insfmu.physics.earth") == ["insfmu.study", "insfmu.study.analysis"]
    assert upward("from ..cli import leave\n", "insfmu.study.report") == ["insfmu.cli", "insfmu.cli.leave"]
    assert upward("from insfmu.physics.attitude import rotate\n", "nav_fmu.strapdown") == []
    stale = imported_modules("def f():\n    from .earth import gravity_i\n", "insfmu.study.report")
    assert stale == {"insfmu.study.earth"} and not _exists("insfmu.study.earth") and _exists("insfmu.physics.earth")
