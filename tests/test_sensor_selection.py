"""Sensor selection (issue 16 item 4): one case per ISA preset, N draws each; the report's
table (rows: presets, columns: DESIGN §7 requirements, cells: draws passing and the worst
margin) against counts made here from the per-draw rows and DESIGN §7's limits."""
import dataclasses
import math
import re
from pathlib import Path

import pytest

from insfmu.study import campaign_cluster, campaign_file, validation_report as sr

ROOT = Path(__file__).resolve().parent.parent

#: DESIGN §7's limits, in the units of the report's columns (deg, deg/s, m/s, rad, deg/h, ppm, mg, ppm)
DESIGN_7 = {"attitude roll": 0.75, "attitude pitch": 0.5, "attitude yaw": 0.5, "attitude rate roll": 0.5,
            "attitude rate pitch": 0.3, "attitude rate yaw": 0.3,
            "speed increment (per interval, sensor axes)": 0.04572,
            "attitude increment (per interval, sensor axes)": math.pi * 2 ** -15, "gyro drift": 0.5, "gyro scale factor": 30.0,
            "accelerometer bias": 1.61, "accelerometer scale factor": 300.0}
PRESETS = ["quasar3000", "ariane5_class", "navigation_grade", "tactical_mems", "ideal"]
CELL = re.compile(r"(\d+)/(\d+) \(([-+][0-9.e+-]+)\)")


def _markdown_rows(finding: sr.Finding) -> dict[str, dict[str, str]]:
    """The finding's table as the report renders it: preset → column → cell text."""
    text = sr.markdown([finding], sr.load_values(), ["sensor_selection"])
    lines = text.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("| ISA preset |"))
    header = [c.strip() for c in lines[start].strip("|").split("|")]
    body = [line for line in lines[start + 2:] if line.startswith("| ")]
    rows = [dict(zip(header, (c.strip() for c in line.strip("|").split("|")))) for line in body]
    return {row["ISA preset"]: row for row in rows}


def test_the_campaign_file_has_one_case_per_preset_on_both_sides():
    campaign = campaign_file.load(sr.CAMPAIGNS / "sensor_selection.toml")
    assert [c.value for c in campaign.cases] == PRESETS
    for case in campaign.cases:
        scenario = case.scenario(campaign.scenario)
        assert scenario.component("ImuSensor").parameters["preset"] == case.value
        assert scenario.component("SensorCorrection").parameters["preset"] == case.value
    for name in ("sensor_selection", "error_budget"):   # the report says: the default mission, our GNSS
        assert "preset" not in campaign_file.load(sr.CAMPAIGNS / f"{name}.toml").scenario.component("Gnss").parameters


def test_the_table_counts_what_each_draw_measured(tmp_path):
    """The file's five presets, 3 draws over 0–3 s: each cell's count and worst margin are
    those of the per-draw values of table.csv against DESIGN §7's limits."""
    campaign = dataclasses.replace(campaign_file.load(sr.CAMPAIGNS / "sensor_selection.toml", stop_time=3.0),
                                   draws=3)
    summary = campaign_cluster.run(campaign, tmp_path, in_process=True)
    assert summary["run"] == 5 and not summary["failed"]
    table = sr.read_table(tmp_path)
    rendered = _markdown_rows(sr.sensor_selection(table, sr.load_values(), {}, {}))
    assert list(rendered) == PRESETS
    per_draw = {p: [row for row in table.rows if row["case"] == f"ISA preset={p}"] for p in PRESETS}
    for preset, draws in per_draw.items():
        assert len(draws) == 3
        every = 0
        for draw in draws:
            every += all(draw[f"requirement.{n}"] <= limit for n, limit in DESIGN_7.items())
        assert rendered[preset]["all"] == f"{every}/3"
        for name, limit in DESIGN_7.items():
            column, = (c for c in rendered[preset] if c.startswith(f"{name} ["))
            passed, measured, margin = CELL.fullmatch(rendered[preset][column]).groups()
            values = [draw[f"requirement.{name}"] for draw in draws]
            assert (int(passed), int(measured)) == (sum(v <= limit for v in values), 3), (preset, name)
            assert float(margin) == pytest.approx(limit - max(values), rel=5e-3, abs=1e-12), (preset, name)
    # the tactical MEMS's datasheet gyro bias, 5 deg/h, is ten times the drift requirement; the ideal ISA has none
    assert rendered["tactical_mems"]["gyro drift [deg/h]"].startswith("0/3")
    assert rendered["ideal"]["all"] == "3/3"


def _draw(roll_deg: float, drift_deg_h: float) -> dict:
    """A per-draw row of a campaign table with two requirements measured."""
    return {"case": "ISA preset=x", "whole run.start": 0.0, "whole run.end": 10.0,
            "requirement.attitude roll": roll_deg,
            "requirement.attitude roll.passed": roll_deg <= 0.75,
            "requirement.gyro drift": drift_deg_h, "requirement.gyro drift.passed": drift_deg_h <= 0.5}


def test_a_cell_counts_the_draws_that_pass_and_the_worst_margin():
    tally = sr.requirement_tally([_draw(0.1, 0.2), _draw(0.9, 0.2), _draw(0.7, 0.2)])
    assert (tally["attitude roll"].passed, tally["attitude roll"].draws) == (2, 3)
    assert tally["attitude roll"].margin == pytest.approx(0.75 - 0.9)
    assert (tally["gyro drift"].passed, tally["gyro drift"].margin) == (3, pytest.approx(0.3))
    assert tally["attitude pitch"].draws == 0 and tally["attitude pitch"].margin is None


def test_the_verdict_names_the_presets_meeting_everything_and_what_the_others_miss():
    table = sr.Table([_draw(0.1, 0.2) | {"case": "ISA preset=good"}, _draw(0.2, 0.1) | {"case": "ISA preset=good"},
                      _draw(0.1, 0.2) | {"case": "ISA preset=bad"}, _draw(0.1, 0.6) | {"case": "ISA preset=bad"}])
    finding = sr.sensor_selection(table, sr.load_values(), {}, {})
    assert [row["all"] for row in finding.rows] == ["2/2", "1/2"]
    assert "2 Monte Carlo draws of 0–10 s" in finding.explanation
    # good's largest values: roll 0.2 of 0.75 deg (27 %), gyro drift 0.2 of 0.5 deg/h (40 %)
    assert "every requirement in every draw: good (its tightest row gyro drift, at 40 % of the limit)." \
        in finding.explanation
    assert "bad misses gyro drift in 1 of 2 draws (worst by 0.1 deg/h)" in finding.explanation


@pytest.mark.parametrize("end, trajectory, said", [(3390.0, {}, True), (3000.0, {}, False),
                                                   (3390.0, {"spin_rate_peak": 0.5}, False)])
def test_a_preset_whose_gyro_range_is_below_the_spin_is_said_to_saturate(end, trajectory, said):
    """ariane5_class's 50 deg/s range against the default mission's spin, pi rad/s = 180 deg/s
    from 3330 s (trajectory_fmu/aldebaran.ssv), if the window reaches it; not against 0.5 rad/s."""
    rows = [_draw(9.0, 0.2) | {"case": f"ISA preset={p}", "whole run.end": end} for p in ("quasar3000", "ariane5_class")]
    finding = sr.sensor_selection(sr.Table(rows), sr.load_values(), {}, trajectory)
    clause = "ariane5_class misses attitude roll in 1 of 1 draws (worst by 8.25 deg) (its gyro range, 50 deg/s, " \
             "is below the spin's 180 deg/s from 3330 s: its gyros saturate)"
    assert (clause in finding.explanation) == said
    assert "its gyros saturate" not in finding.explanation.split(";")[0]     # not the quasar's 1000 deg/s
    assert "quasar3000 misses attitude roll in 1 of 1 draws (worst by 8.25 deg);" in finding.explanation


QUASAR_BUDGET_ISA = {"gyro_bias_deg_h_uncertainty": 0.045, "gyro_arw_deg_rt_h": 0.0,
                     "gyro_scale_factor_ppm_uncertainty": 13.187, "accel_bias_ug_uncertainty": 173.0,
                     "accel_scale_factor_ppm_uncertainty": 291.0, "accel_vrw_m_s_rt_h": 0.0,
                     "gyro_random_max_deg_h": 2.616, "sample_rate_hz": 200.0}


def _budget(tmp_path, entries: list[tuple[str, float | None, float | None, str | None]],
            judged: dict[str, tuple[str, ...]] | None = None, isa: dict | None = None) -> sr.Finding:
    """The budget finding of ``budget.csv`` rows (term, passes, fails, missed), Quasar-like values
    (and ``isa`` over them), each term judged on ``judged[term]`` (default: attitude yaw)."""
    campaign_cluster.write_budgets(tmp_path, [
        {"parameter": f"ImuSensor.{term}", "low": 0.001, "high": 20.0, "passes": passes, "fails": fails,
         "missed": missed, "evaluations": 8, "note": "" if fails else "high still meets every requirement"}
        for term, passes, fails, missed in entries])
    judged = judged or {}
    return sr.error_budget(tmp_path, sr.load_values(), QUASAR_BUDGET_ISA | (isa or {}), "quasar3000",
                           {f"ImuSensor.{term}": judged.get(term, ("attitude yaw",)) for term, *_ in entries})


def test_the_budget_table_gives_each_term_beside_the_quasar_and_the_design_row(tmp_path):
    finding = _budget(tmp_path, [("gyro_bias_deg_h_uncertainty", 0.9, 1.1, "attitude yaw"),
                                 ("gyro_arw_deg_rt_h", 20.0, None, None)])
    bias, arw = finding.rows
    assert bias["allowed / quasar3000"] == pytest.approx(20.0) and arw["allowed / quasar3000"] is None
    assert bias["DESIGN §7 row"] == "gyro drift < 0.5 deg/h" and bias["allowed / row"] == pytest.approx(1.8)
    assert arw["DESIGN §7 row"] is None and arw["allowed / row"] is None
    assert "gyro_bias_deg_h_uncertainty: allowed up to 0.9 (fails at 1.1 on attitude yaw), 20× quasar3000's" \
        in finding.explanation
    assert "gyro_arw_deg_rt_h: still meets every requirement at 20, the top of the search" in finding.explanation
    assert "judged on attitude yaw" in finding.explanation
    # 0.9 deg/h against the row's 0.5: beyond the significant ratio 1.5, the row sets the budget
    assert "allows a gyro drift up to 0.9 deg/h, 1.8× the row's 0.5 deg/h: the row, not the navigation, sets" \
        in finding.explanation


@pytest.mark.parametrize("allowed, reading", [
    (40.0, "gyro scale factor up to 40 ppm, the row's 30 ppm within ×1.5: the row is what the navigation asks"),
    (15.0, "gyro scale factor up to 15 ppm, 2× tighter than the row's 30 ppm: a sensor meeting the row can miss"),
])
def test_the_budget_reading_follows_the_allowed_value_against_the_row(tmp_path, allowed, reading):
    finding = _budget(tmp_path, [("gyro_scale_factor_ppm_uncertainty", allowed, allowed * 1.1, "attitude pitch")])
    assert reading in finding.explanation


@pytest.mark.parametrize("uniform, one", [((421.7, 487.0), True), ((100.0, 120.0), False)])
def test_the_two_random_terms_budgets_are_compared_as_one_white_noise(tmp_path, uniform, one):
    """±m uniform per sample at 200 Hz has σ = m/√3, an angle random walk σ·√τ0 (√h = 60 √s):
    421.7 deg/h gives 421.7/√3 · √(0.005 s) = 17.22 deg/h·√s = 0.2869 deg/√h, inside the
    angle random walk's 0.2626–0.3066; 100 deg/h gives 0.068, below it."""
    finding = _budget(tmp_path, [("gyro_arw_deg_rt_h", 0.2626, 0.3066, "attitude pitch"),
                                 ("gyro_random_max_deg_h", *uniform, "attitude yaw")])
    low = uniform[0] / math.sqrt(3.0) * math.sqrt(1 / 200.0) / 60.0
    assert f"an angle random walk of {low:.3g}–" in finding.explanation
    assert ("the two random terms give one budget." in finding.explanation) == one
    assert ("the two random terms do not give one budget." in finding.explanation) == (not one)


def test_an_accelerometer_bias_budget_is_read_in_the_rows_milli_g(tmp_path):
    finding = _budget(tmp_path, [("accel_bias_ug_uncertainty", 4000.0, 4400.0, "speed increment")])
    assert finding.rows[0]["allowed / row"] == pytest.approx(4.0 / 1.61)
    assert "the navigation allows an accelerometer bias up to 4 mg" in finding.explanation


SPEED = ("speed increment (per interval, sensor axes)",)
ACCEL_ON_SPEED = [("gyro_bias_deg_h_uncertainty", 0.5, 0.56, "attitude pitch"),
                  ("gyro_arw_deg_rt_h", 0.26, 0.31, "attitude pitch"),
                  ("accel_bias_ug_uncertainty", 180.0, 190.0, SPEED[0]),
                  ("accel_scale_factor_ppm_uncertainty", 600.0, 640.0, SPEED[0]),
                  ("accel_vrw_m_s_rt_h", 0.01, 0.012, SPEED[0])]


def test_the_budget_says_which_rows_judged_each_sensors_terms(tmp_path):
    finding = _budget(tmp_path, ACCEL_ON_SPEED, {t: SPEED for t, *_ in ACCEL_ON_SPEED if t.startswith("accel_")})
    assert ("alike, judged on attitude yaw for the gyro terms; on speed increment (per interval, sensor axes) for "
            "the accelerometer terms: ") in finding.explanation
    # one accelerometer term judged elsewhere: the others are named, not "the accelerometer terms"
    finding = _budget(tmp_path, ACCEL_ON_SPEED, {"accel_bias_ug_uncertainty": SPEED, "accel_vrw_m_s_rt_h": SPEED})
    assert ("judged on attitude yaw for gyro_bias_deg_h_uncertainty, gyro_arw_deg_rt_h, "
            "accel_scale_factor_ppm_uncertainty; on speed increment (per interval, sensor axes) for "
            "accel_bias_ug_uncertainty, accel_vrw_m_s_rt_h: ") in finding.explanation


@pytest.mark.parametrize("lsb, said", [
    # DESIGN §5's resolution: the quasar's LSB is the row's limit (analysis.REQUIREMENTS)
    (0.04572, "accelerometer LSB of 0.04572 m/s is 1× the row's 0.04572 m/s: its rounding alone errs by less than "
              "one LSB on any interval, nearly the whole row, and the accelerometer terms share what it leaves"),
    (0.004572, "accelerometer LSB of 0.004572 m/s is 0.1× the row's 0.04572 m/s: its rounding alone errs by less "
               "than one LSB on any interval, and leaves most of the row to the accelerometer terms."),
    (0.0, None)])
def test_the_budget_says_what_the_rounding_leaves_of_the_speed_increment_row(tmp_path, lsb, said):
    """The quantiser's error over any window is r_(j−1) − r_k, |r| ≤ q/2 (imu_fmu/quantisation.py):
    below one LSB; a bias budget of 180 ug beside the quasar's 173 (×1.04, within the significant
    ×1.5) is its own value, the scale factor's 600 ppm beside 291 (×2.06) is not."""
    finding = _budget(tmp_path, ACCEL_ON_SPEED, {t: SPEED for t, *_ in ACCEL_ON_SPEED if t.startswith("accel_")},
                      {"accel_lsb_m_s": lsb})
    if said is None:
        assert "On the speed-increment row" not in finding.explanation
        return
    assert said in finding.explanation
    assert ("accel_bias_ug_uncertainty: its budget is quasar3000's own value within ×1.5: the rounding takes the "
            "row, quasar3000 has no room left on it.") in finding.explanation
    assert "accel_scale_factor_ppm_uncertainty: its budget" not in finding.explanation
    assert "gyro_bias_deg_h_uncertainty: its budget" not in finding.explanation   # not judged on the row


def _report_section(text: str, heading: str) -> tuple[str, list[str]]:
    """The explanation (the paragraph after "Source: ...") and the table lines of the
    report's section ``heading``."""
    lines = text.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith(f"## {heading}"))
    source = next(k for k in range(start, len(lines)) if lines[k].startswith("Source: "))
    explanation = next(line for line in lines[source + 1:] if line)
    first = next(k for k in range(start, len(lines)) if lines[k].startswith("| "))
    end = next((k for k in range(first, len(lines)) if not lines[k].startswith("|")), len(lines))
    return explanation, lines[first:end]


@pytest.mark.parametrize("heading", ["sensor selection", "allowable error budget"])
def test_the_readme_shows_the_tables_and_verdicts_the_report_wrote(heading):
    """The README's copy of a table and of its generated verdict are those in docs/validation."""
    explanation, table = _report_section((ROOT / "docs" / "validation" / "validation.md").read_text(), heading)
    assert len(table) >= 3
    readme = (ROOT / "README.md").read_text().splitlines()
    at = readme.index(table[0])
    assert readme[at:at + len(table)] == table
    assert explanation in readme


def test_the_budget_says_what_the_gyro_rounding_leaves_of_the_attitude_increment_row(tmp_path):
    """The same reading on the Δθ row for the gyro terms judged there: the quasar's gyro LSB,
    π·2⁻¹⁵ rad, is that row's limit; the accelerometer terms, not judged there, are not named."""
    turn = ("attitude pitch", "attitude increment (per interval, sensor axes)")
    judged = {t: (turn if t.startswith("gyro_") else SPEED) for t, *_ in ACCEL_ON_SPEED}
    finding = _budget(tmp_path, ACCEL_ON_SPEED, judged, {"gyro_lsb_rad": math.pi * 2 ** -15, "accel_lsb_m_s": 0.0})
    assert ("On the attitude-increment row, quasar3000's gyro LSB of 9.587e-05 rad is 1× the row's 9.587e-05 rad: "
            "its rounding alone errs by less than one LSB on any interval, nearly the whole row, and the gyro terms "
            "share what it leaves") in finding.explanation
    assert "On the speed-increment row" not in finding.explanation


@pytest.mark.parametrize("preset, missed_by, said", [
    ("quasar3000", 5.5e-10, True),      # under one LSB: the rounding fills the row
    ("quasar3000", 0.0113, False),      # more than one LSB (ariane5_class's saturated spin): another cause
    ("navigation_grade", 5.5e-10, False)])   # its LSB is not the row's limit
def test_a_miss_of_an_increment_row_is_put_on_the_rounding_only_within_one_lsb(preset, missed_by, said):
    from imu_fmu.presets import read_preset
    clause = sr._rounding_fills_the_row(preset, sr.ATTITUDE_INCREMENT, missed_by, sr.load_values())
    assert bool(clause) == said
    if said:
        assert read_preset(preset)["gyro_lsb_rad"] == pytest.approx(math.pi * 2 ** -15)
        assert "its gyro LSB of 9.587e-05 rad is the row's 9.587e-05 rad (1×)" in clause
