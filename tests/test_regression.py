"""Regression: the reference windows of scenarios/reference re-run as referenced, their
tolerances hold what another CPU changes, and a deliberate change of one default parameter
is reported by scenario, variable, time and size."""
import numpy as np
import pytest

from insfmu.study import regression
from trajectory_fmu.trajectory import default_parameters


def test_reference_cases_run_as_referenced(product_fmus):
    assert regression.check(product_fmus) == []


@pytest.mark.parametrize("case", regression.cases(), ids=lambda c: c.name)
def test_reference_tolerances_hold_a_few_ulp_of_difference(product_fmus, case):
    """The references were written on another machine, whose CPU may give other last bits
    of sines, exponentials and powers (numpy's SIMD dispatch, libm's FMA variants): an
    ulp-level difference inside the chain. Modelled by moving the release speed by 4 ulp:
    the run changes, and every variable stays within its case's tolerance (the largest
    change measured: 3 % of the tolerance, the Strapdown's position correction)."""
    speed = default_parameters()["release_speed"]
    moved = speed
    for _ in range(4):
        moved = float(np.nextafter(moved, np.inf))
    exact, changed = (regression.simulate(case, product_fmus, {"Trajectory": {"release_speed": v}})
                      for v in (speed, moved))
    assert not np.array_equal(exact.values, changed.values)
    table = np.column_stack([changed.time, changed.values])
    assert regression.compare(case, ["time", *changed.columns], table, regression.REFERENCE / f"{case.name}.csv") == []


def test_a_changed_default_is_reported_with_scenario_variable_time_and_size(product_fmus):
    case = next(c for c in regression.cases() if c.name == "trajectory-0-400s")
    changed = regression.simulate(case, product_fmus, {"Trajectory": {"shock_stage1_dv": 0.6}})
    problems = regression.compare(case, ["time", *changed.columns],
                                  np.column_stack([changed.time, changed.values]),
                                  regression.REFERENCE / f"{case.name}.csv")
    assert problems
    first = problems[0]
    assert first.startswith("trajectory-0-400s (scenarios/trajectory): Trajectory.")
    assert "differs from the reference from t = 56 s by" in first  # the first row after the 55 s shock
