"""Clean faults (issue 15): SIGINT and SIGTERM stop `insfmu run` between ticks with exit
130 / 143, result.partial.csv and a failure.txt that says where; a batch whose worker dies
names the runs lost, marks its folder failed, and the same command again runs only those."""
import dataclasses
import os
import pty
import re
import select
import signal
import subprocess
import sys
import time
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import component, scenario

from insfmu.cosim import ssp
from insfmu.cosim.results import read_csv

ROOT = Path(__file__).resolve().parent.parent
BATCH_FILES = ["batch.json", "envelope_attitude.png", "envelope_position.png", "envelope_velocity.png",
               "envelopes.csv", "runs.csv"]


def insfmu(*argv: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "insfmu.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)


def wait_for(condition, seconds: float = 120.0, what: str = "") -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


@pytest.fixture
def long_chain(test_fmus, tmp_path):
    """Signal → Counter over 20,000 s at 5 ms: minutes of ticks, never finished here."""
    s = scenario([component(test_fmus, "fast", "Signal", "0.005", {"omega": 0.5}, outputs=("y",)),
                  component(test_fmus, "slow", "Counter", "1", inputs=("u",))],
                 ["fast.y -> slow.u"], "20000", output_interval=Fraction("0.5"))
    return ssp.save(s, tmp_path / "long")


def read_terminal(fd: int, until, seconds: float = 120.0) -> str:
    """What a process wrote to the terminal ``fd``, read until ``until(text)`` or its end."""
    text, deadline = b"", time.monotonic() + seconds
    while not until(text.decode(errors="replace")):
        assert time.monotonic() < deadline, f"timed out; the terminal showed {text[-300:]!r}"
        if select.select([fd], [], [], 0.1)[0]:
            try:
                chunk = os.read(fd, 4096)
            except OSError:  # EIO: the process closed the terminal
                break
            if not chunk:
                break
            text += chunk
    return text.decode(errors="replace")


@pytest.mark.parametrize("number, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_a_run_between_ticks(long_chain, tmp_path, number, code):
    """Ctrl-C was fmi2Fatal of whichever FMU stepped, and once exit 0. The run's standard
    error is a terminal, so that its progress bar says when it is in the ticks."""
    out = tmp_path / "out"
    terminal, child = pty.openpty()
    job = subprocess.Popen([sys.executable, "-m", "insfmu.cli", "run", str(long_chain), "--out", str(out)],
                           stdout=subprocess.PIPE, stderr=child, text=True, cwd=ROOT)
    os.close(child)
    try:
        read_terminal(terminal, lambda text: re.search(r"\]\s+[1-9]\d* %", text))  # 1 % of the ticks done
        job.send_signal(number)
        err = read_terminal(terminal, lambda text: False)
    finally:
        os.close(terminal)
    assert job.wait(timeout=60) == code, err
    assert sorted(p.name for p in out.iterdir()) == ["failure.txt", "result.partial.csv"]
    failure = (out / "failure.txt").read_text()
    found = re.match(rf"interrupted at t = ([0-9.]+) s by {signal.Signals(number).name}: every component had "
                     r"stepped to t, the rows recorded up to then are kept", failure)
    assert found and "fmi2Fatal" not in failure and "Traceback" not in err, failure + err
    header, table = read_csv(out / "result.partial.csv")
    assert header[:3] == ["time", "fast.y", "slow.n"]
    assert 200 <= table[-1, 0] <= float(found.group(1)) < 20000  # past 1 % of the run
    assert np.array_equal(table[:, 0], np.arange(len(table)) * 0.5)
    assert f"insfmu run: stopped (details in {out / 'failure.txt'})" in err


def _children(pid: int) -> list[int]:
    text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    return [int(p) for p in text.split()]


def test_a_batch_that_lost_a_worker_says_which_runs_and_a_rerun_does_only_those(tmp_path):
    """A killed batch left the previous batch's files with no failure marker."""
    out = tmp_path / "batch"
    argv = ["batch", "scenarios/aldebaran", "--runs", "4", "--workers", "2", "--stop-time", "40", "--out", str(out)]
    whole = insfmu(*argv)
    assert whole.wait(timeout=600) == 0, whole.stderr.read()
    previous = (out / "runs.csv").read_text()
    assert sorted(p.name for p in out.iterdir()) == BATCH_FILES
    seed = int(previous.splitlines()[1].split(",")[1])

    job = insfmu(*argv)
    wait_for(lambda: (out / "incomplete.txt").is_file() and len(_children(job.pid)) == 2,
             what="two campaign workers")   # not the kernels' warm-up pool, on a cold kernel cache
    os.kill(_children(job.pid)[1], signal.SIGKILL)  # the second group: runs 2–3
    _, err = job.communicate(timeout=600)
    assert job.returncode == 1, err
    lost = (f"1 of 2 campaign workers did not finish, their runs are lost: runs 2–3 (seeds {seed + 2}–{seed + 3}): "
            f"the worker ended (killed by SIGKILL)")
    assert lost in err and lost in (out / "failure.txt").read_text()
    assert "the same command again runs only the lost runs" in err and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["failure.txt", "parts"]  # the previous batch is gone

    again = insfmu(*argv)
    _, err = again.communicate(timeout=600)
    assert again.returncode == 0, err
    assert f"runs 0–1 (seeds {seed}–{seed + 1}) kept from an earlier run of this batch" in err
    assert sorted(p.name for p in out.iterdir()) == BATCH_FILES
    assert (out / "runs.csv").read_text() == previous  # bit for bit the uninterrupted batch


def test_a_signal_stops_a_batch_and_names_the_runs_lost(tmp_path):
    out = tmp_path / "batch"
    job = insfmu("batch", "scenarios/aldebaran", "--runs", "2", "--workers", "2", "--stop-time", "600",
                 "--out", str(out))
    wait_for(lambda: (out / "incomplete.txt").is_file() and len(_children(job.pid)) == 2,
             what="two campaign workers")   # not the kernels' warm-up pool, on a cold kernel cache
    job.send_signal(signal.SIGTERM)
    _, err = job.communicate(timeout=300)
    assert job.returncode == 143, err
    failure = (out / "failure.txt").read_text()
    assert failure.startswith("interrupted by SIGTERM; 2 of 2 campaign workers did not finish, their runs are "
                              "lost: run 0 (seed ")
    assert "run 1 (seed " in failure and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["failure.txt", "parts"]


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie (an orphan a container's init may never reap)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_signal_while_the_kernels_compile_ends_their_processes_and_writes_nothing(tmp_path):
    """A SIGTERM during a cold start's compilation killed the command and left its two
    compiling processes running on as orphans: now the command ends them, says so and
    exits 143, no folder made."""
    out = tmp_path / "batch"
    job = subprocess.Popen([sys.executable, "-m", "insfmu.cli", "batch", "scenarios/aldebaran", "--runs", "2",
                            "--workers", "2", "--stop-time", "1", "--out", str(out)], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True, cwd=ROOT,
                           env={**os.environ, "INSFMU_CACHE": str(tmp_path / "cold")})
    wait_for(lambda: len(_children(job.pid)) == 2, what="the two processes of the kernels' warm-up")
    compiling = _children(job.pid)
    job.send_signal(signal.SIGTERM)
    _, err = job.communicate(timeout=120)
    assert job.returncode == 143, err
    assert ("insfmu batch: interrupted by SIGTERM while numba compiled the kernels, before any run: nothing was "
            "written") in err and "Traceback" not in err, err
    assert not out.exists()
    wait_for(lambda: not any(_alive(pid) for pid in compiling), seconds=10, what="the compiling processes to end")


def test_a_signal_stops_a_batch_in_this_process_at_a_recorded_tick(tmp_path):
    """One worker runs in the calling process: it stops at the first recorded tick after
    the signal, the folder marked failed with the run lost."""
    from insfmu.cosim.interrupts import StopRequest
    from insfmu.study.campaign import LostRuns, run_campaign
    short = dataclasses.replace(ssp.load(ROOT / "scenarios" / "aldebaran"), stop_time=Fraction(2))
    stop = StopRequest()
    stop.signal = signal.SIGINT
    out = tmp_path / "batch"
    with pytest.raises(LostRuns) as raised:
        run_campaign(short, 1, workers=1, out=out, stop=stop)
    message = (f"interrupted at t = 0 s by SIGINT: run 0 (seed {short.seed}) lost; the same command again runs "
               "them")
    assert str(raised.value) == message and raised.value.signal == signal.SIGINT
    assert (out / "failure.txt").read_text() == message + "\n"
    assert sorted(p.name for p in out.iterdir()) == ["failure.txt", "parts"]


def test_a_second_run_into_the_folder_of_a_running_one_is_refused(long_chain, tmp_path):
    """Two runs into one folder both exited 0 and one result was lost."""
    out = tmp_path / "out"
    first = insfmu("run", str(long_chain), "--out", str(out))
    wait_for(lambda: (out / "incomplete.txt").is_file(), what="the first run to claim its folder")
    second = insfmu("run", str(long_chain), "--out", str(out))
    _, err = second.communicate(timeout=60)
    assert second.returncode == 2
    assert f"insfmu run: {out}: insfmu run test (pid {first.pid}) is writing into this folder" in err
    first.send_signal(signal.SIGINT)
    assert first.wait(timeout=60) == 130  # the first run's outcome alone (rows, if it had recorded any)
    assert {p.name for p in out.iterdir()} - {"result.partial.csv"} == {"failure.txt"}
    assert (out / "failure.txt").read_text().startswith("interrupted at t = ")
