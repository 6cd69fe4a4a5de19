"""Campaign files (issue 16): schema errors that name the file and the key, the same table
on a 2-worker dask LocalCluster as in-process, reruns that do only what changed, failed
cases stored and the rest run, a worker killed mid-campaign."""
import json
import os
import threading
import time
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from insfmu.cli import main
from insfmu.study import campaign_cluster, campaign_file

ROOT = Path(__file__).resolve().parent.parent
ALDEBARAN = (ROOT / "scenarios" / "aldebaran").as_posix()


def _file(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(f'[campaign]\nscenario = "{ALDEBARAN}"\n' + text)
    return path


SWEEP = '''stop_time = 2.0
draws = 2
base = false
segments = ["whole run"]

[[sweep]]
parameter = ["ImuSensor.gyro_arw_deg_rt_h", "SensorCorrection.gyro_arw_deg_rt_h"]
values = [0.0, 0.1, 1.0]
'''


@pytest.mark.parametrize("text, message", [
    ("[oops]\n", r"\[oops\]: unknown table; valid tables are"),
    ("colour = 3\n", r"\[campaign\] colour: unknown key; valid keys are"),
    ("draws = 0\n", r"\[campaign\] draws: 0: give at least 1"),
    ("[set]\n\"Strapdown.loop_tolerance\" = -1.0\n", r"\[set\] Strapdown.loop_tolerance: .*-1"),
    ("draws = true\n", r"\[campaign\] draws: True is a Boolean; give a <class 'int'>"),
    ("stop_time = -1\n", r"\[campaign\] stop_time: -1 s is not after the scenario's start time 0 s"),
    ("[set]\n\"Strapdown.nothing\" = 1\n", r"\[set\] Strapdown.nothing: 'Strapdown.nothing=1': Strapdown has no variable "
                                           r"'nothing'; valid parameters:"),
    ("[[sweep]]\nparameter = \"Gnss.fix_interval\"\nvalues = [\"one\"]\n",
     r"\[\[sweep\]\] 1 values\[0\]: 'Gnss.fix_interval=one': 'one' is not a valid Real"),
    ("[[sweep]]\nparameter = \"Gnss.fix_interval\"\nvalues = [1.0, 1.0]\n",
     r"cases: 'Gnss.fix_interval=1.0' is listed twice"),
    ("base = false\n", r"\[campaign\] base: false, and no \[\[sweep\]\], \[\[grid\]\] or \[\[budget\]\]: nothing to run"),
    ("[[grid]]\n\"Gnss.fix_interval\" = []\n", r"\[\[grid\]\] 1: give one or more"),
    ("[[budget]]\nparameter = \"Gnss.latency\"\nlow = 0.0\nhigh = 0.5\nrequirements = [\"speed\"]\n",
     r"\[\[budget\]\] 1 requirements: \['speed'\]: give a list of DESIGN §7 rows among"),
    ("[[budget]]\nparameter = \"Gnss.latency\"\nlow = 0.5\nhigh = 0.5\n", r"\[\[budget\]\] 1: low = 0.5 is not below high"),
])
def test_a_bad_campaign_file_is_refused_with_its_file_and_key(tmp_path, text, message):
    path = _file(tmp_path, text)
    with pytest.raises(campaign_file.CampaignFileError, match=message) as caught:
        campaign_file.load(path)
    assert str(caught.value).startswith(f"{path}: ")


def test_a_bad_campaign_file_is_exit_2_before_anything_runs(tmp_path, capsys):
    path = _file(tmp_path, "draws = 0\n")
    assert main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "[campaign] draws: 0: give at least 1" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_sweeps_and_grids_expand_into_their_cases(tmp_path):
    path = _file(tmp_path, '''[[sweep]]
parameter = "Gnss.fix_interval"
values = [1.0, 2.0]

[[grid]]
"Gnss.latency" = [0.0, 0.2]
"Strapdown.hybridisation" = ["position", "modified"]
''')
    campaign = campaign_file.load(path)
    assert [c.name for c in campaign.cases] == [
        "base", "Gnss.fix_interval=1.0", "Gnss.fix_interval=2.0",
        "Gnss.latency=0.0;Strapdown.hybridisation=position", "Gnss.latency=0.0;Strapdown.hybridisation=modified",
        "Gnss.latency=0.2;Strapdown.hybridisation=position", "Gnss.latency=0.2;Strapdown.hybridisation=modified"]
    assert campaign.swept == ("Gnss.fix_interval", "Gnss.latency", "Strapdown.hybridisation")
    assert campaign.cases[4].scenario(campaign.scenario).component("Strapdown").parameters["hybridisation"] == \
        "modified"


def test_a_local_cluster_gives_the_in_process_table_bit_for_bit(tmp_path):
    """3 values × 2 draws over 0–2 s, once in this process, once on 2 dask workers; then a
    rerun does no work, and a changed value reruns only its case."""
    path = _file(tmp_path, SWEEP)
    campaign = campaign_file.load(path)
    alone = campaign_cluster.run(campaign, tmp_path / "alone", in_process=True)
    spread = campaign_cluster.run(campaign, tmp_path / "spread", workers=2)
    assert alone["run"] == spread["run"] == 3 and not alone["failed"] and not spread["failed"]
    table = (tmp_path / "alone" / "table.csv").read_bytes()
    assert table == (tmp_path / "spread" / "table.csv").read_bytes()
    assert len(table.decode().splitlines()) == 1 + 3 * 2
    assert campaign_cluster.run(campaign, tmp_path / "spread", workers=2)["run"] == 0
    path.write_text(path.read_text().replace("values = [0.0, 0.1, 1.0]", "values = [0.0, 0.1, 2.0]"))
    again = campaign_cluster.run(campaign_file.load(path), tmp_path / "spread", in_process=True)
    assert (again["run"], again["skipped"]) == (1, 2)


def test_a_failing_case_is_stored_with_its_error_and_the_others_run(tmp_path):
    """A sensor sampled at 400 Hz on the scenario's 5 ms steps is a valid value that fails
    at its first sample: stored with its error, the 200 Hz case runs."""
    path = _file(tmp_path, '''stop_time = 1.0
base = false

[[sweep]]
parameter = "ImuSensor.sample_rate_hz"
values = [200.0, 400.0]
''')
    summary = campaign_cluster.run(campaign_file.load(path), tmp_path / "out", in_process=True)
    assert list(summary["failed"]) == ["ImuSensor.sample_rate_hz=400.0"]
    assert "differs from the sample period" in summary["failed"]["ImuSensor.sample_rate_hz=400.0"]
    stored = {p.name.rsplit("-", 1)[0]: json.loads(p.read_text()) for p in (tmp_path / "out" / "cases").iterdir()}
    assert stored["ImuSensor.sample_rate_hz=200.0"]["error"] is None
    assert len(stored["ImuSensor.sample_rate_hz=200.0"]["rows"]) == 1
    lines = (tmp_path / "out" / "table.csv").read_text().splitlines()
    assert lines[0].endswith(",error") and "differs from the sample period" in lines[2]


def test_a_worker_killed_mid_campaign_still_gives_every_case_once(tmp_path):
    """Four cases of 0–20 s on 2 workers; once a case is running, its worker process is
    killed (its nanny starts another): the scheduler runs the lost case again, and the
    campaign ends with every case stored once."""
    from dask.distributed import Client, LocalCluster

    path = _file(tmp_path, SWEEP.replace("stop_time = 2.0", "stop_time = 20.0").replace(
        "values = [0.0, 0.1, 1.0]", "values = [0.0, 0.1, 1.0, 2.0]"))
    campaign = campaign_file.load(path)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    killed = []

    def kill_one():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            busy = [worker for worker, tasks in client.processing().items() if tasks]
            if busy:
                time.sleep(0.5)
                try:
                    client.run(os._exit, 1, workers=[busy[0]])
                except Exception:   # the worker died under the call: what was wanted
                    pass
                killed.append(busy[0])
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one)
    killer.start()
    try:
        summary = campaign_cluster.run(campaign, tmp_path / "out", scheduler=cluster.scheduler_address)
    finally:
        killer.join()
        client.close()
        cluster.close()
    assert killed and summary["failed"] == {} and summary["run"] == 4
    stored = sorted(p.name.rsplit("-", 1)[0] for p in (tmp_path / "out" / "cases").iterdir())
    assert stored == sorted(c.slug for c in campaign.cases)
    assert len((tmp_path / "out" / "table.csv").read_text().splitlines()) == 1 + 4 * 2


def test_the_campaign_command_claims_its_folder_and_keeps_the_stored_cases(tmp_path, capsys):
    """Through the command: the folder is locked and marked while it runs, a rerun finds
    the stored cases (nothing runs) and writes the table again."""
    path = _file(tmp_path, SWEEP.replace("values = [0.0, 0.1, 1.0]", "values = [0.0]"))
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out), "--in-process"]) == 0
    assert "1 cases run, 0 already done, 0 failed" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["cases", "plots", "table.csv",
                                                                                    "table.parquet"]
    assert main(["campaign", str(path), "--out", str(out), "--in-process"]) == 0
    assert "0 cases run, 1 already done" in capsys.readouterr().out


def _roll_budget(tmp_path: Path, bounds: str) -> Path:
    """A campaign of one budget on the initial roll error over 0–10 s, 6 steps, ``bounds`` its
    low, high (and scale) lines."""
    return _file(tmp_path, "stop_time = 10.0\nbase = false\n\n[[budget]]\n"
                           "parameter = \"Strapdown.initial_attitude_error_b[1]\"\nsteps = 6\n" + bounds)


def test_a_budget_finds_the_largest_initial_roll_error_the_requirement_allows(tmp_path):
    """Over 0–10 s the roll error is the initial one (the attitude is never corrected, the gyro
    drift adds micro-radians): the bisection on initial_attitude_error_b[1] in [0, 0.05] rad
    must bracket the roll requirement, 0.75° = 0.01309 rad, within 0.05/2^6 rad; a rerun
    runs no case again."""
    path = _roll_budget(tmp_path, "low = 0.0\nhigh = 0.05\n")
    summary = campaign_cluster.run(campaign_file.load(path), tmp_path / "out")
    budget, = summary["budgets"]
    limit = np.radians(0.75)
    assert budget["passes"] < limit < budget["fails"]
    assert budget["fails"] - budget["passes"] == pytest.approx(0.05 / 2 ** 6, rel=1e-12)
    assert budget["missed"] == "attitude roll" and budget["evaluations"] == 8
    lines = (tmp_path / "out" / "budget.csv").read_text().splitlines()
    assert lines[0] == "parameter,low,high,passes,fails,missed,evaluations,note" and len(lines) == 2
    cases = len(list((tmp_path / "out" / "cases").iterdir()))
    assert campaign_cluster.run(campaign_file.load(path), tmp_path / "out")["budgets"] == [budget]
    assert len(list((tmp_path / "out" / "cases").iterdir())) == cases == 8


def test_a_log_budget_halves_the_ratio(tmp_path):
    """scale = "log": the same bracket of the roll requirement from [1e-4, 1] rad, each
    step halving the interval's ratio (its last ratio 1e4^(1/64))."""
    path = _roll_budget(tmp_path, "low = 0.0001\nhigh = 1.0\nscale = \"log\"\n")
    budget, = campaign_cluster.run(campaign_file.load(path), tmp_path / "out")["budgets"]
    assert budget["passes"] < np.radians(0.75) < budget["fails"]
    assert budget["fails"] / budget["passes"] == pytest.approx(1e4 ** (1 / 64), rel=1e-9)


def test_a_sweep_has_its_label_and_its_own_overrides(tmp_path):
    path = _file(tmp_path, '''[[sweep]]
label = "free"
parameter = "Gnss.fix_interval"
values = [2.0]
set = { "Strapdown.hybridisation" = "free" }
''')
    campaign = campaign_file.load(path)
    base, free = campaign.cases
    assert (free.name, free.family, free.value) == ("free=2.0", "free", 2.0)
    assert free.scenario(campaign.scenario).component("Strapdown").parameters["hybridisation"] == "free"
    assert base.scenario(campaign.scenario).component("Strapdown").parameters.get("hybridisation") != "free"


def test_the_ins_rate_sets_the_sensor_rate_and_every_step_but_the_gnss(tmp_path):
    campaign = campaign_file.load(_file(tmp_path, "[[sweep]]\nparameter = \"ins_rate_hz\"\nvalues = [400.0]\n"))
    scenario = campaign.cases[1].scenario(campaign.scenario)
    steps = {c.name: c.step for c in scenario.components}
    assert scenario.base_step == Fraction(1, 400) and steps.pop("Gnss") == Fraction(1, 10)
    assert set(steps.values()) == {Fraction(1, 400)}
    assert {scenario.component(c).parameters["sample_rate_hz"] for c in ("ImuSensor", "SensorCorrection")} == {400.0}
    assert campaign.swept == ("ins_rate_hz",)


@pytest.mark.parametrize("value, message", [
    ("0.0", r"ins_rate_hz = 0.0: give a rate in Hz above 0"),
    ("7.0", r"ins_rate_hz = 7.0: the Gnss's step 0.1 s is not a whole multiple of 1/7 s")])
def test_an_ins_rate_off_the_other_steps_is_refused(tmp_path, value, message):
    path = _file(tmp_path, f"[[sweep]]\nparameter = \"ins_rate_hz\"\nvalues = [{value}]\n")
    with pytest.raises(campaign_file.CampaignFileError, match=r"\[\[sweep\]\] 1 values\[0\]: " + message):
        campaign_file.load(path)


def test_a_window_given_on_loading_cuts_every_case(tmp_path):
    path = _file(tmp_path, "stop_time = 100.0\n")
    assert campaign_file.load(path, stop_time=20.0).scenario.stop_time == 20
    assert campaign_file.load(path, stop_time=500.0).scenario.stop_time == 100
    with pytest.raises(campaign_file.CampaignFileError, match=r"--stop-time 0.0 s is not after"):
        campaign_file.load(path, stop_time=0.0)
