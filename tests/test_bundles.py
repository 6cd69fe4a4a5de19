"""One FMU, its own code (issue 15): FMUs in one process share their bundled modules (the
first copy imported wins), so an FMU whose bundled code differs from a copy the process
already has is refused, exit 2, with a message naming both, before any folder is touched."""
import shutil
import zipfile
from pathlib import Path

import pytest
from conftest import component, scenario

import insfmu.fmi.units
from insfmu.cli import main
from insfmu.cosim import ssp
from insfmu.fmi import bundles


def changed_copy(fmu: Path, folder: Path, member: str, text: str) -> Path:
    """A copy of ``fmu`` in ``folder`` whose resources member ``member`` is ``text``
    (added if the FMU has no such member)."""
    folder.mkdir(parents=True, exist_ok=True)
    copy = folder / fmu.name
    with zipfile.ZipFile(fmu) as original, zipfile.ZipFile(copy, "w", zipfile.ZIP_DEFLATED) as changed:
        for item in original.infolist():
            if item.filename != f"resources/{member}":
                changed.writestr(item, original.read(item))
        changed.writestr(f"resources/{member}", text)
    return copy


def chain(signal: Path, counter: Path, tmp_path: Path, name: str) -> Path:
    s = scenario([component(signal.parent, "fast", "Signal", "0.1", outputs=("y",)),
                  component(counter.parent, "slow", "Counter", "1", inputs=("u",))], ["fast.y -> slow.u"], "2")
    return ssp.save(s, tmp_path / name)


def test_two_fmus_with_different_copies_of_a_module_are_refused(test_fmus, tmp_path, capsys):
    """The issue's case: a changed FMU whose own copy of a module differs never ran, the copy
    of the FMU loaded first did."""
    module = f"block_{tmp_path.name.replace('-', '_')}/__init__.py"  # a module no other test bundles
    signal = changed_copy(test_fmus / "Signal.fmu", tmp_path / "a", module, "GAIN = 1\n")
    counter = changed_copy(test_fmus / "Counter.fmu", tmp_path / "b", module, "GAIN = 2\n")
    out = tmp_path / "out"
    assert main(["run", str(chain(signal, counter, tmp_path, "s")), "--out", str(out), "--allow-outside-sources"]) == 2
    err = capsys.readouterr().err
    first, second = sorted([signal, counter])
    assert (f"insfmu run: {second} and {first} bundle different copies of {module}: one process runs one copy of "
            f"each module, so {second} would run {first}'s") in err
    assert not out.exists()


def test_an_fmu_whose_copy_differs_from_an_imported_module_is_refused(test_fmus, tmp_path, capsys):
    changed = changed_copy(test_fmus / "Signal.fmu", tmp_path / "changed", "insfmu/fmi/units.py",
                           Path(insfmu.fmi.units.__file__).read_text() + "# changed\n")
    assert main(["run", str(chain(changed, test_fmus / "Counter.fmu", tmp_path, "s")), "--out",
                 str(tmp_path / "out"), "--allow-outside-sources"]) == 2
    assert (f"{changed} bundles a copy of insfmu/fmi/units.py that differs from {insfmu.fmi.units.__file__}, which this "
            f"process has already imported and would run instead") in capsys.readouterr().err


def test_fmus_built_from_one_tree_share_their_code(test_fmus, product_fmus, tmp_path):
    """The FMUs of one build agree file for file (and with the code this process runs), so
    every scenario of the project passes the check."""
    copy = tmp_path / "copy"
    shutil.copytree(test_fmus, copy)
    sources = sorted([*test_fmus.glob("*.fmu"), *product_fmus.glob("*.fmu"), *copy.glob("*.fmu")])
    bundles.check(sources)
    assert all("insfmu/cosim/master.py" in bundles.bundled_files(s) for s in sources)
    with pytest.raises(bundles.BundleError, match="Signal.fmu bundles a copy of insfmu/fmi/units.py"):
        bundles.check([changed_copy(test_fmus / "Signal.fmu", tmp_path / "changed", "insfmu/fmi/units.py", "")])


def test_a_file_the_loaded_package_lacks_is_no_conflict(tmp_path, monkeypatch):
    """The Trajectory FMU bundles its slave script beside trajectory_fmu/, not in it; a
    process whose trajectory_fmu came from that FMU must still accept the other FMUs,
    which bundle trajectory_fmu/trajectory_slave.py. A file the package does hold and
    that differs is still refused."""
    package = tmp_path / "bundled_probe"
    package.mkdir()
    (package / "__init__.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    import bundled_probe  # noqa: F401 (imported: the process's copy)
    assert bundles._differs_from_loaded("bundled_probe/absent.py", "0" * 64) is None
    assert bundles._differs_from_loaded("bundled_probe/__init__.py", "0" * 64) == package / "__init__.py"
