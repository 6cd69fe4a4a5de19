"""insfmu.cosim.scratch: one temporary root per process, gone with it — after `insfmu run` (which
ends with os._exit), after a process that was killed, never while its owner lives. Each
case runs in its own process, with its own temporary folder (TMPDIR)."""
import os
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def insfmu(tmp: Path, *args: str) -> subprocess.CompletedProcess:
    """``insfmu args`` as the console script runs it (main, then leave: os._exit)."""
    return subprocess.run([sys.executable, "-c", "import sys; from insfmu.cli import entry; sys.argv[0] = 'insfmu'; "
                                                 "entry()", *args],
                          env={**os.environ, "TMPDIR": str(tmp)}, capture_output=True, text=True, timeout=600)


def roots(tmp: Path) -> list[Path]:
    return sorted(tmp.glob("insfmu_*"))


def test_a_run_and_an_ssp_leave_nothing_in_the_temporary_folder(tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    scenario = ROOT / "scenarios" / "trajectory"
    archive = tmp_path / "trajectory.ssp"
    assert insfmu(tmp, "export", str(scenario), str(archive)).returncode == 0
    done = insfmu(tmp, "run", str(archive), "--stop-time", "1", "--out", str(tmp_path / "out"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out" / "result.csv").is_file()
    assert roots(tmp) == []   # the FMUs were extracted (9 MB for the chain) and the archive unpacked: all gone
    assert insfmu(tmp, "validate", str(archive)).returncode == 0 and roots(tmp) == []


def test_the_root_of_a_killed_process_is_removed_by_the_next_one(tmp_path):
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    holder = subprocess.Popen([sys.executable, "-c", "from insfmu.cosim import scratch; import sys, time; "
                               "print(scratch.folder('x_'), flush=True); time.sleep(600)"],
                              env=env, stdout=subprocess.PIPE, text=True)
    folder = Path(holder.stdout.readline().strip())
    assert folder.is_dir() and folder.parent.parent == tmp_path
    # a live owner's root is kept
    subprocess.run([sys.executable, "-c", "from insfmu.cosim import scratch; scratch.root()"], env=env, check=True)
    assert folder.is_dir()
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    assert folder.is_dir()   # a killed process cleans nothing up
    subprocess.run([sys.executable, "-c", "from insfmu.cosim import scratch; scratch.root()"], env=env, check=True)
    assert not folder.parent.exists() and roots(tmp_path) == []


def test_a_root_whose_pid_was_reused_by_another_process_is_stale(tmp_path):
    """The name holds the owner's start time: a live process of that PID that started
    at another time is not the owner."""
    mine = os.getpid()
    (tmp_path / f"insfmu_{mine}-1-abcdef").mkdir()   # "started at tick 1": not this process
    from insfmu.cosim import scratch
    removed = scratch.remove_stale(tmp_path)
    assert removed == [tmp_path / f"insfmu_{mine}-1-abcdef"] and roots(tmp_path) == []


def test_a_forked_child_gets_a_root_of_its_own_and_leaves_the_parents(tmp_path):
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    script = ("import os, sys\nfrom insfmu.cosim import scratch\nparent = scratch.root()\npid = os.fork()\n"
              "if pid == 0:\n    child = scratch.root()\n    assert child != parent\n    scratch.remove()\n"
              "    os._exit(0 if parent.is_dir() and not child.exists() else 1)\n"
              "_, status = os.waitpid(pid, 0)\nprint(status, parent.is_dir())\n")
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert done.stdout.split() == ["0", "True"], done.stderr
    assert roots(tmp_path) == []   # the parent's, at its exit


def test_a_process_that_leaves_by_os_exit_after_remove_leaves_nothing(tmp_path):
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    subprocess.run([sys.executable, "-c", "import os; from insfmu.cosim import scratch; scratch.folder('a_'); "
                    "scratch.remove(); os._exit(0)"], env=env, check=True)
    assert roots(tmp_path) == []
    subprocess.run([sys.executable, "-c", "import os; from insfmu.cosim import scratch; scratch.folder('a_'); os._exit(0)"],
                   env=env, check=True)
    assert len(roots(tmp_path)) == 1   # os._exit without remove: stale, removed by the next root
    subprocess.run([sys.executable, "-c", "from insfmu.cosim import scratch; scratch.root()"], env=env, check=True)
    assert roots(tmp_path) == []
