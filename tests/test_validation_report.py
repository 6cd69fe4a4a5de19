"""The source's §8 study beside ours (issue 16 items 2, 4, 5, 6): the campaign files parse and
name the sweeps the report reads, one file runs on a short window, and every verdict is
computed — it flips when the numbers do (synthetic tables)."""
import math
from pathlib import Path

import numpy as np
import pytest

from insfmu.study import campaign_cluster, campaign_file, validation_report as sr

ROOT = Path(__file__).resolve().parent.parent
CAMPAIGNS = sorted((ROOT / "scenarios" / "campaigns").glob("*.toml"))
VALUES = sr.load_values()
QUASAR = {"gyro_random_max_deg_h": 2.616, "accel_bias_ug_uncertainty": 173.0, "gyro_bias_deg_h_uncertainty": 0.045,
          "accel_scale_factor_ppm_uncertainty": 291.0, "gyro_scale_factor_ppm_uncertainty": 13.187}


@pytest.mark.parametrize("path", [p for p in CAMPAIGNS if p.name != "source8_values.toml"], ids=lambda p: p.name)
def test_every_campaign_file_parses_and_validates(path):
    campaign = campaign_file.load(path)
    assert campaign.cases or campaign.budgets


def test_the_report_reads_sweeps_the_campaign_files_have():
    labels = {name: {c.family for c in campaign_file.load(sr.CAMPAIGNS / f"{name}.toml").cases} for name in sr.FAMILIES}
    source = Path(sr.__file__).read_text()
    for name, found in labels.items():
        for label in found - {""}:
            assert f'"{label}"' in source, f"{name}.toml sweep {label!r} is not read by the report"
    assert "8.5 INS rate" in labels["source8"] and "8.1.3 initial position error" in labels["source8"]


def test_the_source_values_name_every_column(tmp_path):
    text = sr.VALUES.read_text().replace("position_m = [0.5, 23.5, 52.0, 78.0, 105.0]", "position_m = [0.5]")
    (tmp_path / "values.toml").write_text(text)
    with pytest.raises(ValueError, match=r"values.toml: \[table11\]: give the columns .*lengths"):
        sr.load_values(tmp_path / "values.toml")


def test_the_vertical_channel_file_runs_on_a_short_window(tmp_path):
    """0–20 s of the file: 7 m of initial altitude error grows as δr̈ = ∂g/∂r δr along the truth."""
    campaign = campaign_file.load(sr.CAMPAIGNS / "vertical_channel.toml", stop_time=20.0)
    summary = campaign_cluster.run(campaign, tmp_path, in_process=True)
    assert summary["run"] == 2 and not summary["failed"]
    table = sr.read_table(tmp_path)
    error, base = table.family("6.3 initial altitude error")[7.0][0], table.base()[0]
    ours = np.array([error[f"final.position_{a}"] - base[f"final.position_{a}"] for a in "RSW"])
    r0 = np.array([6390140.0, 0.0, 0.0])
    expected = sr.altitude_error_growth(7.0 * r0 / np.linalg.norm(r0), 20.0, dict(
        campaign.scenario.component("Trajectory").parameters))["rsw"]
    assert ours[0] > 7.0
    assert np.linalg.norm(ours - expected) < 1e-4 * np.linalg.norm(expected)


@pytest.mark.parametrize("ours, theirs, factor, expected", [
    (1.9, 1.0, 2.0, True), (2.1, 1.0, 2.0, False), (0.51, 1.0, 2.0, True), (0.49, 1.0, 2.0, False),
    (None, 1.0, 2.0, None), (0.0, 1.0, 2.0, None)])
def test_magnitudes_agree_within_the_factor(ours, theirs, factor, expected):
    assert sr.agrees(ours, theirs, factor) is expected


def test_trends_and_changes_flip_with_the_numbers():
    assert sr.same_trend([1, 2, 3], [10, 20, 30]) is True
    assert sr.same_trend([1, 3, 2], [10, 20, 30]) is False
    assert sr.grows([1.0, 1.1, 5.0]) is True and sr.grows([1.0, 1.1, 1.05]) is False
    assert [sr.change(r, 1.5) for r in (1.6, 1.4, 0.7, 0.6)] == ["raises", "negligible", "negligible", "lowers"]


def _rows(label, by_value, keys, base):
    rows = [{"case": "base", **{k: v for k, v in zip(keys, base)}}]
    for value, figures in by_value.items():
        rows.append({"case": f"{label}={value}", **dict(zip(keys, figures))})
    return sr.Table(rows)


def _table11(scale):
    src = VALUES["table11"]
    keys = [f"{sr.BEFORE_FIX}.position", f"{sr.BEFORE_VU}.velocity", f"{sr.BEFORE_FIX}.end"]
    by_value = {dv: (p * scale, v * scale, 35.0) for dv, p, v in
                zip(src["initial_velocity_error_m_s"][1:], src["position_m"][1:], src["velocity_m_s"][1:])}
    return _rows("8.1.1 initial velocity error", by_value, keys,
                 (src["position_m"][0] * scale, src["velocity_m_s"][0] * scale, 35.0))


def test_table11_verdict_flips_with_the_magnitude():
    near, far = sr.table11(_table11(1.5), VALUES, QUASAR), sr.table11(_table11(3.0), VALUES, QUASAR)
    assert near.magnitude is True and far.magnitude is False
    assert near.trend is True and far.trend is True
    assert "δv0 × 158 s" in far.explanation      # the slope is computed: 3 × Table 11's own 52.7 s


def test_table11_trend_flips_when_a_maximum_falls():
    table = _table11(1.0)
    table.rows[3][f"{sr.BEFORE_FIX}.position"] = 1.0     # δv0 = 1.5 below δv0 = 1
    assert sr.table11(table, VALUES, QUASAR).trend is False


def _random_walk(cruise_at_1e3):
    keys = [f"{sr.BEFORE_VU}.position", f"{sr.CRUISE}.position"]
    levels = {1e-4 / sr.UG: (1.0, 1.1), 1e-3 / sr.UG: (1.0, cruise_at_1e3), 1e-2 / sr.UG: (2.0, 4.0)}
    return _rows("8.2.1 accelerometer random walk", levels, keys, (1.0, 1.0))


def test_a_statement_of_the_source_is_judged_on_the_ratios():
    assert sr.accelerometer_random_walk(_random_walk(1.2), VALUES, QUASAR).trend is True
    assert sr.accelerometer_random_walk(_random_walk(2.0), VALUES, QUASAR).trend is False


def test_the_accelerometer_floor_is_its_bias_term_in_free_fall():
    """0–5 s is the free fall: a specific force near zero (0.037 m/s²) and nearly constant, so the
    scale-factor term is s ∫(T − t)‖f‖ dt ≈ s Δv T/2; the bias gives √3 b T²/2."""
    trajectory = dict(campaign_file.load(sr.CAMPAIGNS / "source8.toml").scenario.component("Trajectory").parameters)
    floor = sr.accelerometer_floor(5.0, 291.0, 173.0, trajectory)
    assert floor["sensed_dv"] < 0.05 * 5.0
    assert floor["scale_factor_m"] == pytest.approx(291e-6 * floor["sensed_dv"] * 5.0 / 2, rel=0.02)
    assert floor["bias_m"] == pytest.approx(math.sqrt(3) * 173e-6 * 9.80665 * 25 / 2, rel=1e-12)


def test_the_j2_j4_verdict_follows_the_source_figure():
    """The finding's magnitude flips with the source's value; its terms are the zonal
    accelerations integrated along the truth (J3 out of the plane of this z = 0 trajectory)."""
    trajectory = dict(campaign_file.load(sr.CAMPAIGNS / "gravity_model.toml").scenario.component("Trajectory").parameters)
    terms = sr.zonal_velocity_error(145.0, trajectory)
    measured = terms["J3"] + terms["J4"]
    rows = [{"case": "base", **{f"final.velocity_{a}": 0.0 for a in "RSW"}},
            {"case": "5.3 gravity order in the algorithm=2", **{f"final.velocity_{a}": v for a, v in zip("RSW", measured)}}]
    far = sr.gravity_model(sr.Table(rows), VALUES, QUASAR, trajectory)
    near = sr.gravity_model(sr.Table(rows), {**VALUES, "figure44": {**VALUES["figure44"], "velocity_difference_m_s":
                                                                    float(np.linalg.norm(measured))}}, QUASAR, trajectory)
    assert far.magnitude is False and near.magnitude is True
    assert abs(terms["J3"][2]) > 0.99 * np.linalg.norm(terms["J3"])


def _gnss_grid(e2):
    rows = []
    for preset, errors in (("source", (0.05, e2, 0.2)), ("insfmu", (8.8, 8.8, 8.8))):
        for interval, e in zip((1.0, 2.0, 3.0), errors):
            rows.append({"case": f"Gnss.preset={preset};Gnss.fix_interval={interval}", "Gnss.preset": preset,
                         "Gnss.fix_interval": interval, f"{sr.CRUISE}.position": e, f"{sr.CRUISE}.velocity": e / 10,
                         f"{sr.BEFORE_VU}.position": 3.0})
    return sr.Table(rows)


def test_the_gnss_rate_verdict_needs_both_longer_intervals_worse_and_alike():
    assert sr.gnss_rate(_gnss_grid(0.15), VALUES, QUASAR).trend is True
    assert sr.gnss_rate(_gnss_grid(0.06), VALUES, QUASAR).trend is False     # 2 s as good as 1 s
    finding = sr.gnss_rate(_gnss_grid(0.15), VALUES, QUASAR)
    assert "3× and 4× the 1 s one" in finding.explanation and "our extension" in finding.explanation


def test_the_coast_window_is_judged_against_the_burn_on_the_profile():
    """The circularisation burns at the apogee passage of our profile (3199 s): a 390–3345 s
    window holds it, one stopped at 3195 s does not."""
    trajectory = dict(campaign_file.load(sr.CAMPAIGNS / "source8_coast.toml").scenario.component("Trajectory").parameters)
    burn = sr._burn_start(trajectory)
    assert 3190 < burn < 3200
    assert "holds the circularisation burn" in sr._coast_note(burn, 3345.0)
    assert "the coast alone" in sr._coast_note(burn, float(campaign_file.load(sr.CAMPAIGNS / "source8_coast.toml")
                                               .scenario.stop_time))


def _finding(name: str, value: float, plot: str | None = None) -> sr.Finding:
    plots = [] if plot is None else [{"file": plot, "x": "level [m]", "y": f"max ‖δr‖ [m] of {name}", "log_x": False,
                                      "series": [sr.Series("ours", [1.0, 2.0], [value, 2 * value], [0.0, 0.0],
                                                           [value, 3 * value])]}]
    return sr.Finding(name, "§8.1", "the source's words", [{"level [m]": 1.0, "max [m]": value, "agree": True}],
                      True, None, f"{name}: {value:g} m", plots)


def test_the_kept_report_reads_back_as_it_was_written():
    """docs/validation as written: its findings read back render the same validation.md."""
    folder = ROOT / "docs" / "validation"
    findings, campaigns = sr.read_report(folder)
    assert sr.markdown(findings, VALUES, campaigns) == (folder / "validation.md").read_text()
    assert all((folder / plot["file"]).is_file() for f in findings for plot in f.plots)


def test_an_update_replaces_the_findings_found_and_keeps_the_others(tmp_path):
    sr.write([_finding("a", 1.0, "a.png"), _finding("b", 2.0, "b.png")], VALUES, ["one"], tmp_path)
    png_a = (tmp_path / "a.png").read_bytes()
    (tmp_path / "a.png").write_bytes(b"kept")         # an update does not draw a kept finding's plot again
    previous, campaigns = sr.read_report(tmp_path)
    found = [_finding("b", 5.0, "b.png"), _finding("c", 3.0)]
    sr.write(sr.updated(previous, found), VALUES, [*campaigns, "two"], tmp_path)
    whole = tmp_path / "whole"
    sr.write([_finding("a", 1.0, "a.png"), *found], VALUES, ["one", "two"], whole)
    assert (tmp_path / "validation.md").read_text() == (whole / "validation.md").read_text()
    assert (tmp_path / "validation.json").read_text() == (whole / "validation.json").read_text()
    assert (tmp_path / "a.png").read_bytes() == b"kept" and (whole / "a.png").read_bytes() == png_a
    assert (tmp_path / "b.png").read_bytes() == (whole / "b.png").read_bytes()


def test_an_update_without_a_report_says_so(tmp_path, capsys):
    assert sr.main(["--out", str(tmp_path / "out"), "--campaigns", str(tmp_path), "--update"]) == 2
    assert "no validation.json and validation.md to update" in capsys.readouterr().err
