"""The insfmu command: run writes result.csv and summary.json; bad input exits 2 with a message."""
import dataclasses
import json
import os
import stat
import subprocess
import sys
import zipfile
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import component, scenario

from insfmu.cli import main
from insfmu.cosim import ssp
from insfmu.cosim.master import run
from insfmu.cosim.results import read_csv
from insfmu.cosim.ssp import ARCHIVE_TIME
from insfmu.fmi import host_env
from insfmu.fmi.host_env import host_environment
from insfmu.fmi.seeding import component_seed


@pytest.fixture
def chain(test_fmus, tmp_path):
    s = scenario([component(test_fmus, "fast", "Signal", "0.005", {"omega": 0.5}, outputs=("y",)),
                  component(test_fmus, "slow", "Counter", "1", inputs=("u",))],
                 ["fast.y -> slow.u"], "100", seed=5, output_interval=Fraction("0.5"))
    return ssp.save(s, tmp_path / "chain")


def test_run_writes_cross_check_csv_and_summary(chain, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(chain.parent), "--out", str(out)]) == 0
    header, table = read_csv(out / "result.csv")
    assert header[:3] == ["time", "fast.y", "slow.n"]
    assert table.shape == (201, 6)
    assert np.array_equal(table[:, 0], np.arange(201) * 0.5)
    assert np.array_equal(table[:, 1], np.sin(0.5 * table[:, 0]))  # %.17g reads back bit for bit
    summary = json.loads((out / "summary.json").read_text())
    calls = {name: c["do_step_calls"] for name, c in summary["components"].items()}
    assert calls == {"fast": 20000, "slow": 100} and calls["fast"] == 200 * calls["slow"]
    assert summary["seed"] == 5 and summary["base_step"] == 0.005 and summary["algorithm"] == "gauss-seidel"
    out = capsys.readouterr().out
    assert "fast                         0.005         20000" in out and "slow.n" in out


def test_set_and_stop_time_override_the_scenario(chain, tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(chain), "--out", str(out), "--stop-time", "10", "--set", "fast.omega=0.25",
                 "--jacobi"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_time"] == 10 and summary["components"]["fast"]["parameters"] == {"omega": 0.25}
    assert summary["algorithm"] == "jacobi"


def test_seed_replaces_the_run_seed(chain, tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(chain), "--out", str(out), "--stop-time", "1", "--seed", "9"]) == 0
    assert json.loads((out / "summary.json").read_text())["seed"] == 9
    header, table = read_csv(out / "result.csv")
    assert table[-1, header.index("slow.seed_out")] == component_seed(9, "slow")


def test_failed_run_leaves_no_complete_looking_file(test_fmus, tmp_path, capsys):
    s = scenario([component(test_fmus, "bad", "Faulty", "0.1", {"mode": 1, "t_fail": 0.5})], stop="1")
    out = tmp_path / "out"
    assert main(["run", str(ssp.save(s, tmp_path / "bad")), "--out", str(out)]) == 1
    assert sorted(p.name for p in out.iterdir()) == ["failure.txt", "result.partial.csv"]
    assert "deliberate failure" in (out / "failure.txt").read_text()
    assert "component 'bad': fmi2DoStep at t = 0.5 s" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["run", "nowhere"], "insfmu run: nowhere: no such scenario"),
    (["run", "{chain}", "--set", "fast.omega"], "expected Component.parameter=value"),
    (["run", "{chain}", "--set", "fast.omega=fast"], "'fast' is not a valid Real for fast.omega"),
    (["run", "{chain}", "--stop-time", "soon"], "--stop-time 'soon' is not a number"),
    (["run", "{chain}", "--stop-time", "0.0001"], "run length (stop time - start time) = 0.0001 s is not"),
    (["run", "{chain}", "--seed", "-1"], "insfmu run: --seed -1: give an integer in [0, 2147483647]"),
    (["validate", "{chain}", "--set", "slow.omega=1"], "slow has no variable 'omega'"),
    (["info", "nothing.fmu"], "insfmu info: nothing.fmu: no such FMU file"),
])
def test_bad_input_exits_2_with_one_message(chain, capsys, argv, message):
    assert main([a.format(chain=chain) for a in argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_validate_and_info_describe_what_they_read(chain, test_fmus, capsys):
    assert main(["validate", str(chain)]) == 0
    assert "valid; 2 components, 1 connections, base step 0.005 s, 20000 ticks, order fast → slow" in capsys.readouterr().out
    assert main(["info", str(test_fmus / "Gain.fmu")]) == 0
    out = capsys.readouterr().out
    assert "Gain (FMI 2.0" in out and "parameter" in out and "y " in out


@pytest.mark.parametrize("command", [[], ["build"], ["run"], ["validate"], ["info"], ["export"], ["scenario", "new"]])
def test_help_of_every_command(command):
    done = subprocess.run([sys.executable, "-m", "insfmu.cli", *command, "--help"], capture_output=True, text=True)
    assert done.returncode == 0 and "usage: insfmu" in done.stdout


def test_host_env_prints_export_lines_of_this_python(capsys):
    """The printout, run by a shell, gives the values of insfmu.fmi.host_env (what
    tests/test_c_host.py runs the C host with): this Python's home and the folder of numpy."""
    environment = host_environment()
    assert main(["info", "--host-env"]) == (1 if environment.problems else 0)
    out = capsys.readouterr().out
    shell = subprocess.run(["sh", "-c", f'{out}\nprintf "%s\\n%s" "$PYTHONHOME" "$PYTHONPATH"'],
                           capture_output=True, text=True, env={})
    home, path = shell.stdout.split("\n")
    assert {"PYTHONHOME": home, "PYTHONPATH": path} == environment.variables()
    assert home == sys.base_prefix and str(Path(np.__file__).parent.parent) in path.split(os.pathsep)
    if environment.libpython:
        assert f"LD_PRELOAD={environment.libpython} HOST" in out and Path(environment.libpython).is_file()


def test_host_env_finds_libpython_from_sysconfig(monkeypatch, tmp_path, capsys):
    (tmp_path / "x86_64-linux-gnu").mkdir()
    (tmp_path / "x86_64-linux-gnu" / "libpython3.11.so.1.0").write_bytes(b"")
    config = {"Py_ENABLE_SHARED": 1, "LIBDIR": str(tmp_path), "INSTSONAME": "libpython3.11.so.1.0",
              "LDLIBRARY": "libpython3.11.so", "MULTIARCH": "x86_64-linux-gnu"}
    monkeypatch.setattr(host_env.sysconfig, "get_config_var", config.get)
    assert host_environment().libpython == str(tmp_path / "x86_64-linux-gnu" / "libpython3.11.so.1.0")
    config["MULTIARCH"] = None  # none of the names is there
    assert main(["info", "--host-env"]) == 1
    err = capsys.readouterr().err
    assert f"no shared libpython found: none of {tmp_path / 'libpython3.11.so.1.0'}" in err


def test_host_env_says_what_to_do_without_a_shared_python(monkeypatch, capsys):
    monkeypatch.setattr(host_env.sysconfig, "get_config_var", {"Py_ENABLE_SHARED": 0}.get)
    monkeypatch.setattr(host_env, "PACKAGES", ("numpy", "no_such_package"))
    assert main(["info", "--host-env"]) == 1
    captured = capsys.readouterr()
    assert "LD_PRELOAD" not in captured.out and "# PROBLEM: this Python" in captured.out
    assert "is built without a shared libpython (sysconfig Py_ENABLE_SHARED = 0)" in captured.err
    assert "--enable-shared" in captured.err
    assert "no_such_package is not installed" in captured.err and "export PYTHONPATH=" in captured.out


def test_export_packs_a_scenario_with_its_fmus_into_one_ssp(tmp_path, capsys):
    """scenarios/trajectory (FMU in ../../fmus, parameters from an .ssv) → one archive: the
    .ssd first, the FMU under resources/ and the .ssd pointing there, regular files of mode
    0644, the same bytes at every export, the archive an ordinary file (mode as the umask
    says); it runs as the folder does."""
    folder = Path(__file__).resolve().parent.parent / "scenarios" / "trajectory"
    first, second = tmp_path / "a.ssp", tmp_path / "b.ssp"
    assert main(["export", str(folder), str(first)]) == 0 and main(["export", str(folder), str(second)]) == 0
    assert f"{first}: 2 files (SystemStructure.ssd, resources/Trajectory.fmu)" in capsys.readouterr().out
    umask = os.umask(0)
    os.umask(umask)
    assert first.read_bytes() == second.read_bytes() and stat.S_IMODE(first.stat().st_mode) == 0o666 & ~umask
    with zipfile.ZipFile(first) as archive:
        members = archive.infolist()
        ssd = archive.read("SystemStructure.ssd").decode()
    assert [m.filename for m in members] == ["SystemStructure.ssd", "resources/Trajectory.fmu"]
    assert {m.external_attr >> 16 for m in members} == {0o100644} and {m.date_time for m in members} == {ARCHIVE_TIME}
    assert 'source="resources/Trajectory.fmu"' in ssd and "../" not in ssd
    assert members[1].file_size == (folder / "../../fmus/Trajectory.fmu").stat().st_size
    short = {"stop_time": Fraction(5)}
    packed = run(dataclasses.replace(ssp.load(first), **short))
    original = run(dataclasses.replace(ssp.load(folder), **short))
    assert packed.columns == original.columns and np.array_equal(packed.values, original.values)
    assert main(["export", str(folder), str(tmp_path / "a.zip")]) == 2
    assert "a.zip: an exported scenario is an .ssp archive; give a file name ending in .ssp" in capsys.readouterr().err


def test_the_first_run_of_a_code_compiles_its_kernels_ahead_and_says_so(tmp_path, monkeypatch, capsys):
    """The cold start (numba compiling the kernels) is said on screen and done ahead, once per
    code version: after a run marks it compiled, the same code does neither, other code does."""
    from insfmu import cli
    from insfmu.cosim import warmup
    from insfmu.numerics import jit
    from insfmu.study import campaign_file
    compiled = []
    monkeypatch.setattr(jit, "CACHE", tmp_path / "numba")
    monkeypatch.setattr(warmup, "compile_kernels", lambda scenario, stream, lanes, stop: compiled.append(scenario))
    monkeypatch.setattr(campaign_file, "code_digest", lambda: "a" * 64)
    marker = cli._compile_ahead("the scenario")
    assert "numba compiles the kernels now" in capsys.readouterr().err and compiled == ["the scenario"]
    jit.mark_compiled(marker)
    cli._compile_ahead("the scenario")
    assert capsys.readouterr().err == "" and len(compiled) == 1
    monkeypatch.setattr(campaign_file, "code_digest", lambda: "b" * 64)
    cli._compile_ahead("the scenario")
    assert "numba compiles the kernels now" in capsys.readouterr().err and len(compiled) == 2
