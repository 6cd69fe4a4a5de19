"""Fuzzing (issue 15): scenario documents, ``--set`` values and replay files drawn by
hypothesis give a clear error with exit code 2 or a valid scenario (exit 0), never a
traceback. ``insfmu validate`` is the command: it runs every check a run makes before
its simulation (schemas, names, types, domains, each block built from its values, the
run's size), so what passes it starts a run.

The scenarios live in a copy of the project's layout (``<tmp>/scenarios/x`` beside
``<tmp>/fmus``) so that their FMU sources follow the source rule. The case counts are in
the README's "Robustness" section; a failure prints the smallest document or value
hypothesis found."""
import random
import re
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from insfmu.cli import main

ROOT = Path(__file__).resolve().parent.parent
SET_CASES, DOCUMENT_CASES, REPLAY_CASES = 150, 120, 80
FUZZ = settings(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
                derandomize=True)


@pytest.fixture(scope="module")
def layout(product_fmus, tmp_path_factory):
    """<tmp>/fmus (the product FMUs) and <tmp>/scenarios/aldebaran, <tmp>/scenarios/replay."""
    root = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(product_fmus, root / "fmus", ignore=shutil.ignore_patterns(".built"))
    aldebaran = root / "scenarios" / "aldebaran"
    aldebaran.mkdir(parents=True)
    shutil.copy(ROOT / "scenarios" / "aldebaran" / "SystemStructure.ssd", aldebaran)
    replay = root / "scenarios" / "replay"
    replay.mkdir()
    text = (ROOT / "scenarios" / "validation" / "replay_orbit_i79" / "SystemStructure.ssd").read_text()
    (replay / "SystemStructure.ssd").write_text(text.replace("../data/orbit_i79.csv", "orbit.csv").replace(
        "../../../fmus/", "../../fmus/"))
    lines = (ROOT / "scenarios" / "validation" / "data" / "orbit_i79.csv").read_text().splitlines()[:400]
    (replay / "orbit.csv").write_text("\n".join(lines) + "\n")
    return root


def _outcome(argv: list[str], capsys) -> tuple[int, str]:
    """(exit code, stderr) of the ``insfmu`` command; an exception escaping it fails the test."""
    try:
        code = main(argv)
    except SystemExit as stop:   # argparse's own refusals are exit 2 with a usage line
        code = stop.code
    return code, capsys.readouterr().err


def _assert_clear(code: int, err: str, what) -> None:
    assert code in (0, 2), (what, code, err)
    if code == 2:
        assert err.startswith("insfmu validate: ") or err.startswith("usage: "), (what, err)
        assert "Traceback" not in err, (what, err)


def _parameters(scenario: Path) -> list[str]:
    """Component.parameter of every parameter of the scenario's FMUs."""
    from insfmu.cosim import ssp
    loaded = ssp.load(scenario)
    return sorted(f"{c.name}.{v.name}" for c in loaded.components for v in ssp.model_description(c.source).modelVariables
                  if v.causality == "parameter")


VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-2**70, max_value=2**70).map(str),
    st.sampled_from(["", "true", "false", "nan", "-inf", "1e309", "0x10", "1,5", " 3", "none", "savage", "replay",
                     "../../etc/passwd", "a;b", "0 35; 1 1", "120 0.3 x 0 10", "ideal", "quasar3000"]),
    st.text(max_size=12))


@settings(FUZZ, max_examples=SET_CASES)
@given(data=st.data())
def test_set_values_give_a_clear_error_or_a_valid_scenario(layout, capsys, data):
    scenario = layout / "scenarios" / "aldebaran"
    name = data.draw(st.sampled_from(_parameters(scenario)))
    value = data.draw(VALUES)
    code, err = _outcome(["validate", str(scenario), "--set", f"{name}={value}", "--stop-time", "10"], capsys)
    _assert_clear(code, err, f"{name}={value!r}")


def _mutate(text: str, rng: random.Random) -> str:
    """One to three edits of a scenario document: an attribute's value replaced, an
    attribute or an element removed, an element repeated, a number changed, text cut."""
    for _ in range(rng.randint(1, 3)):
        attributes = list(re.finditer(r'(\w+(?::\w+)?)="([^"]*)"', text))
        kind = rng.choice(["value", "drop_attribute", "drop_element", "repeat_element", "number", "cut"])
        if kind == "value" and attributes:
            m = rng.choice(attributes)
            new = rng.choice(["", "-1", "nan", "1e400", "0", "x", "Strapdown", "../x.fmu", "9" * 30, "0.0001"])
            text = text[:m.start(2)] + new + text[m.end(2):]
        elif kind == "drop_attribute" and attributes:
            m = rng.choice(attributes)
            text = text[:m.start()] + text[m.end():]
        elif kind in ("drop_element", "repeat_element"):
            elements = list(re.finditer(r"<(ssd:Connection|ssd:Connector|ssv:Parameter|osp:StepSizeHint)\b[^>]*/>",
                                        text))
            if elements:
                m = rng.choice(elements)
                text = text[:m.start()] + ("" if kind == "drop_element" else m.group() * 2) + text[m.end():]
        elif kind == "number":
            numbers = list(re.finditer(r'"(-?\d+\.?\d*(?:e-?\d+)?)"', text))
            if numbers:
                m = rng.choice(numbers)
                text = text[:m.start(1)] + repr(float(m.group(1)) * rng.choice([-1, 0, 1e-9, 7, 1e12])) + \
                    text[m.end(1):]
        elif kind == "cut":
            text = text[:rng.randrange(len(text))]
    return text


@settings(FUZZ, max_examples=DOCUMENT_CASES)
@given(seed=st.integers(min_value=0, max_value=2**32 - 1))
def test_scenario_documents_give_a_clear_error_or_a_valid_scenario(layout, capsys, seed):
    original = (layout / "scenarios" / "aldebaran" / "SystemStructure.ssd").read_text()
    folder = layout / "scenarios" / f"mutant_{seed}"
    folder.mkdir(exist_ok=True)
    (folder / "SystemStructure.ssd").write_text(_mutate(original, random.Random(seed)))
    try:
        code, err = _outcome(["validate", str(folder), "--stop-time", "10"], capsys)
    finally:
        shutil.rmtree(folder)
    _assert_clear(code, err, f"mutation seed {seed}")


CELLS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.sampled_from(["", "x", "1e999", " "]),
                  st.text(alphabet="0123456789.-e", max_size=8))


@settings(FUZZ, max_examples=REPLAY_CASES)
@given(data=st.data())
def test_replay_files_give_a_clear_error_or_a_valid_scenario(layout, capsys, data):
    """The replay file's header kept, cut or changed; some cells replaced; rows swapped."""
    replay = layout / "scenarios" / "replay"
    lines = (replay / "orbit.csv").read_text().splitlines()
    header = data.draw(st.sampled_from([lines[0], "time,x,y,z", "time,x,y,z,vx,vy,vz,q0", "", "t,x,y,z,vx,vy,vz",
                                        lines[0] + ",qw,qx,qy,qz", lines[0].replace("vz", "vx")]))
    rows = [line.split(",") for line in lines[1:data.draw(st.integers(min_value=1, max_value=len(lines)))]]
    for _ in range(data.draw(st.integers(min_value=0, max_value=4))):
        if rows:
            row = rows[data.draw(st.integers(min_value=0, max_value=len(rows) - 1))]
            row[data.draw(st.integers(min_value=0, max_value=len(row) - 1))] = data.draw(CELLS)
    if len(rows) > 2 and data.draw(st.booleans()):
        i = data.draw(st.integers(min_value=0, max_value=len(rows) - 2))
        rows[i], rows[i + 1] = rows[i + 1], rows[i]
    path = replay / "fuzzed.csv"
    path.write_text("\n".join([header, *(",".join(r) for r in rows)]) + "\n")
    code, err = _outcome(["validate", str(replay), "--set", f"Trajectory.replay_file={path}", "--stop-time", "10"],
                         capsys)
    _assert_clear(code, err, path.read_text()[:300])
