"""Output folders (issue 15, "one run per output folder"): results go under --out or
results/<safe name>; a folder is claimed before the simulation (a file, an unwritable place
or a folder another command holds are refused with exit 2, before any FMU is loaded);
what an earlier run left is removed, so a folder holds one outcome, whole or marked failed;
report, regress and the validation report refuse a failed, unfinished or mixed folder; a
full disk fails the run with nothing that looks whole."""
import dataclasses
import errno
import json
import os
import re
from collections import namedtuple
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import component, scenario

from insfmu.cli import main
from insfmu.cosim import master, outfolder, results, ssp
from insfmu.cosim.outfolder import OutputError, OutputFolder, check_outcome, folder_name
from insfmu.study import campaign, regression, validation_report

ROOT = Path(__file__).resolve().parent.parent
RUN_FILES = ["result.csv", "summary.json"]
shutil_usage = namedtuple("usage", "total used free")
FAILED_FILES = ["failure.txt", "result.partial.csv"]


@pytest.fixture
def chain(test_fmus, tmp_path):
    """Signal → Counter over 10 s, and the same chain failing at t = 0.5 s."""
    good = scenario([component(test_fmus, "fast", "Signal", "0.005", {"omega": 0.5}, outputs=("y",)),
                     component(test_fmus, "slow", "Counter", "1", inputs=("u",))],
                    ["fast.y -> slow.u"], "10", output_interval=Fraction("0.5"))
    bad = scenario([component(test_fmus, "bad", "Faulty", "0.1", {"mode": 1, "t_fail": 0.5})], stop="1")
    return ssp.save(good, tmp_path / "good"), ssp.save(bad, tmp_path / "bad")


def names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def no_simulation(monkeypatch):
    """Make any simulation fail the test: what is refused must be refused before it."""
    def refused(*args, **kwargs):
        raise AssertionError("the simulation ran")
    monkeypatch.setattr(master, "run", refused)


@pytest.mark.parametrize("name, folder", [("../../x", "_.._x"), ("/abs/path", "_abs_path"), ("..", "scenario"),
                                          ("a b/c", "a_b_c"), ("aldebaran-2", "aldebaran-2")])
def test_a_scenario_name_is_one_safe_folder_under_results(name, folder):
    assert folder_name(name) == folder
    assert outfolder.default_folder(None, name) == Path("results") / folder


def test_a_hostile_scenario_name_writes_only_under_results(chain, tmp_path, monkeypatch):
    """A name of ../../x or /abs wrote result.csv outside results/ and overwrote a file there."""
    good, _ = chain
    work = tmp_path / "work" / "deep"
    work.mkdir(parents=True)
    victim = tmp_path / "x"
    victim.write_text("precious")
    monkeypatch.chdir(work)
    for name in ("../../x", str(tmp_path / "abs")):
        hostile = ssp.save(dataclasses.replace(ssp.load(good), name=name), tmp_path / "hostile")
        assert main(["run", str(hostile)]) == 0
    assert victim.read_text() == "precious" and not (tmp_path / "abs").exists()
    assert names(work / "results") == ["_.._x", folder_name(str(tmp_path / "abs"))]
    assert names(work / "results" / "_.._x") == RUN_FILES


def test_a_failed_run_removes_the_previous_result(chain, tmp_path, capsys):
    good, bad = chain
    out = tmp_path / "out"
    assert main(["run", str(good), "--out", str(out)]) == 0
    assert main(["run", str(bad), "--out", str(out)]) == 1
    assert names(out) == FAILED_FILES
    assert "component 'bad': fmi2DoStep at t = 0.5 s" in (out / "failure.txt").read_text()
    assert f"details in {out / 'failure.txt'}" in capsys.readouterr().err


def test_a_good_run_removes_an_earlier_failure_and_report(chain, tmp_path):
    good, bad = chain
    out = tmp_path / "out"
    assert main(["run", str(bad), "--out", str(out)]) == 1
    (out / "report.html").write_text("an old report of another scenario")
    (out / "notes.txt").write_text("mine")  # not an insfmu file: left alone
    assert main(["run", str(good), "--out", str(out)]) == 0
    assert names(out) == ["notes.txt", *RUN_FILES]


def test_a_second_command_into_a_held_folder_is_refused(chain, tmp_path, capsys, monkeypatch):
    """Two runs into one folder both exited 0 and one result was lost."""
    good, _ = chain
    out = tmp_path / "out"
    with OutputFolder(out, "insfmu run first") as first:
        no_simulation(monkeypatch)
        assert main(["run", str(good), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"insfmu run: {out}: insfmu run first (pid {os.getpid()}) is writing into this folder" in err
        assert names(out) == [".insfmu.lock", "incomplete.txt"]
        first.done()
    assert names(out) == []  # the lock goes with its holder


@pytest.mark.parametrize("case", ["file", "below a file", "unwritable"])
def test_an_unusable_out_is_refused_before_the_simulation(chain, tmp_path, capsys, monkeypatch, case):
    """--out that is a file or unwritable: the whole simulation ran, then a traceback."""
    good, _ = chain
    taken = tmp_path / "taken"
    taken.write_text("precious")
    if case == "unwritable" and os.geteuid() == 0:
        out, expected = Path("/sys/insfmu_out"), "cannot create the output folder (Operation not permitted)"
    elif case == "unwritable":
        out, expected = tmp_path / "locked", "cannot write in the output folder (Permission denied)"
        out.mkdir(mode=0o500)
    else:
        out = taken if case == "file" else taken / "sub"
        expected = ("the output folder is a file" if case == "file" else
                    "cannot create the output folder (Not a directory)")
    no_simulation(monkeypatch)
    assert main(["run", str(good), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"insfmu run: {out}: {expected}" in err and "Traceback" not in err
    assert taken.read_text() == "precious"


def test_a_full_disk_fails_the_run_and_leaves_nothing_that_looks_whole(chain, tmp_path, capsys, monkeypatch):
    good, _ = chain
    out = tmp_path / "out"
    assert main(["run", str(good), "--out", str(out)]) == 0
    writes = []

    def full(stream, *args, **kwargs):
        writes.append(stream)
        stream.write("0.5,1.2")  # a part of a table, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(results.np, "savetxt", full)
    assert main(["run", str(good), "--out", str(out)]) == 1
    assert writes and names(out) == ["failure.txt"]
    failure = (out / "failure.txt").read_text()
    assert "the run finished but its results could not be written" in failure and "No space left" in failure
    assert "result.partial.csv could not be written" in failure
    assert "No space left on device" in capsys.readouterr().err


def test_report_refuses_a_failed_an_unfinished_and_a_mixed_folder(chain, tmp_path, capsys):
    """report read such folders without a word."""
    good, bad = chain
    failed, unfinished, mixed = tmp_path / "failed", tmp_path / "unfinished", tmp_path / "mixed"
    assert main(["run", str(bad), "--out", str(failed)]) == 1
    for folder in (unfinished, mixed):
        assert main(["run", str(good), "--out", str(folder)]) == 0
    (unfinished / "incomplete.txt").write_text("insfmu run good started at … (pid 1)")  # a killed run
    (mixed / "runs.csv").write_text("run,seed\n")  # a batch's file beside a run's
    capsys.readouterr()
    for folder, message in ((failed, "holds a failed run (failure.txt: component 'bad': fmi2DoStep at t = 0.5 s"),
                            (unfinished, "holds a command that did not finish (incomplete.txt: insfmu run good"),
                            (mixed, "holds the files of another command (runs.csv) beside those of a run")):
        before = names(folder)
        assert main(["report", str(folder)]) == 2
        assert f"insfmu report: {folder}: {message}" in capsys.readouterr().err
        assert names(folder) == before  # nothing written


def test_a_killed_command_leaves_its_folder_marked_incomplete(tmp_path):
    """The marker of a claimed folder stays if the process dies (nothing removes it); the
    previous outcome is gone, so nothing there looks whole."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs.csv").write_text("the previous batch")
    folder = OutputFolder(out, "insfmu batch x")
    folder.__enter__()
    folder._unlock()  # what the system does when the process is killed
    assert names(out) == ["incomplete.txt"]
    assert "insfmu batch x started at" in (out / "incomplete.txt").read_text()
    with pytest.raises(OutputError, match="holds a command that did not finish"):
        check_outcome(out, "batch")


def test_regress_refuses_a_reference_folder_that_is_not_one_set(tmp_path):
    folder = tmp_path / "reference"
    folder.mkdir()
    (folder / "cases.json").write_text((regression.REFERENCE / "cases.json").read_text())
    with pytest.raises(regression.RegressionError, match=r"cases without a reference \['aldebaran-0-150s'"):
        regression.check(folder=folder)
    (folder / "failure.txt").write_text("insfmu regress --update stopped by OSError: disk full")
    with pytest.raises(regression.RegressionError, match="holds a failed run .failure.txt: insfmu regress --update"):
        regression.check(folder=folder)


def test_regress_update_writes_nothing_when_a_case_fails(tmp_path, monkeypatch):
    folder = tmp_path / "reference"
    folder.mkdir()
    spec = json.loads((regression.REFERENCE / "cases.json").read_text())
    (folder / "cases.json").write_text(json.dumps({"cases": spec["cases"][:2]}))
    (folder / "trajectory-0-400s.csv").write_text("the old reference")
    calls = []

    def simulate(case, fmus=None, overrides=None):
        calls.append(case.name)
        if len(calls) == 2:
            raise master.SimulationError(f"{case.name}: deliberate")
        return master.Result(None, None, ["x"], np.zeros(1), np.zeros((1, 1)), {}, 0.0, False)
    monkeypatch.setattr(regression, "simulate", simulate)
    with pytest.raises(master.SimulationError, match="deliberate"):
        regression.update(folder=folder)
    assert names(folder) == ["cases.json", "trajectory-0-400s.csv"]
    assert (folder / "trajectory-0-400s.csv").read_text() == "the old reference"


def test_the_validation_report_claims_its_folder_before_it_reads(tmp_path, capsys, monkeypatch):
    taken = tmp_path / "taken"
    taken.write_text("precious")
    monkeypatch.setattr(validation_report, "build", lambda *a, **k: pytest.fail("the tables were read"))
    assert validation_report.main(["--out", str(taken), "--campaigns", str(tmp_path)]) == 2
    assert f"error: {taken}: the output folder is a file" in capsys.readouterr().err
    out = tmp_path / "validation"
    with OutputFolder(out, "validation report"):
        assert validation_report.main(["--out", str(out), "--campaigns", str(tmp_path)]) == 2
        assert "validation report (pid" in capsys.readouterr().err
    monkeypatch.undo()
    assert validation_report.main(["--out", str(out), "--campaigns", str(tmp_path / "none")]) == 2
    assert "no campaign table under" in capsys.readouterr().err
    assert (out / "failure.txt").is_file() and not (out / "validation.md").exists()


@pytest.mark.parametrize("command", ["run", "batch"])
def test_a_disk_without_room_for_the_results_is_refused_before_the_simulation(chain, tmp_path, capsys,
                                                                             monkeypatch, command):
    """A full disk: the whole simulation ran, then a traceback, and the work was lost."""
    good, _ = chain
    monkeypatch.setattr(outfolder.shutil, "disk_usage", lambda path: shutil_usage(total=10**9, used=10**9 - 1000,
                                                                                  free=1000))
    no_simulation(monkeypatch)
    monkeypatch.setattr(campaign, "run_lanes", lambda *a, **k: pytest.fail("the batch ran"))
    out = tmp_path / "out"
    scenario_path = str(good) if command == "run" else str(ROOT / "scenarios" / "aldebaran")
    argv = [command, scenario_path, "--out", str(out)] + (["--runs", "2", "--stop-time", "10"] if command == "batch" else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    what = "result.csv" if command == "run" else "the batch (its envelope parts and files)"
    assert re.search(rf"insfmu {command}: {re.escape(str(out))}: {re.escape(what)} needs up to [0-9.,]+ MB and the "
                     r"disk has 0.0 MB free; free some space", err), err
    assert names(out) == []
