"""SSP 1.0 scenarios: round trip, hand-written .ssd + .ssv, libcosim's multi-rate example,
and one message per kind of bad input."""
import dataclasses
import math
import os
import re
import shutil
import zipfile
from fractions import Fraction
from pathlib import Path

import pytest
from conftest import component, scenario
from lxml import etree

from insfmu.cli import main
from insfmu.cosim import ssp
from insfmu.cosim.master import run
from insfmu.cosim.scenario import Connector
from insfmu.cosim.ssp import SspError
from insfmu.fmi.seeding import component_seed

EXAMPLE = Path(__file__).resolve().parent / "data" / "ssp-multirate"  # shared/examples/ssp-multirate, which libcosimpy runs


def _chain(fmus):
    return scenario([component(fmus, "src", "Signal", "0.01", {"omega": 2.0, "phase": 0.25}, outputs=("y",)),
                     component(fmus, "gain", "Gain", "0.02", {"k": -3.5, "u": 1.0}, ("u",), ("y",)),
                     component(fmus, "cnt", "Counter", None, {"seed": 4})],
                    ["src.y -> gain.u"], "2", base_step=Fraction("0.01"), output_interval=Fraction("0.1"),
                    seed=42, recorded=("gain.*", "src.y"))


def _same(a, b):
    strip = dict(origin=None, components=tuple(dataclasses.replace(c, source_text="") for c in a.components))
    other = dict(origin=None, components=tuple(dataclasses.replace(c, source_text="") for c in b.components))
    return dataclasses.replace(a, name="x", **strip) == dataclasses.replace(b, name="x", **other)


@pytest.mark.parametrize("form", ["folder", "file.ssd", "archive.ssp"])
def test_written_scenario_reads_back_identically(test_fmus, tmp_path, form):
    original = _chain(test_fmus)
    written = ssp.save(original, tmp_path / form)
    loaded = ssp.load(written if form != "folder" else tmp_path / form)
    if form == "archive.ssp":  # the FMUs now come from the archive
        assert {c.source.name for c in loaded.components} == {"Signal.fmu", "Gain.fmu", "Counter.fmu"}
        loaded = dataclasses.replace(loaded, components=tuple(
            dataclasses.replace(c, source=test_fmus / c.source.name) for c in loaded.components))
    assert _same(original, loaded)
    assert loaded.component("gain").parameters == {"k": -3.5, "u": 1.0}
    assert type(loaded.component("cnt").parameters["seed"]) is int


def _example(tmp_path, test_fmus):
    """The shared libcosim example, with our Gain test FMU as resources/Gain.fmu."""
    folder = tmp_path / "example"
    shutil.copytree(EXAMPLE, folder)
    (folder / "resources").mkdir()
    shutil.move(folder / "b.ssv", folder / "resources" / "b.ssv")
    shutil.copy(test_fmus / "Gain.fmu", folder / "resources" / "Gain.fmu")
    return folder


def test_hand_written_ssd_with_ssv_binding_runs_multi_rate(test_fmus, tmp_path):
    """The example libcosimpy runs: a at 0.05 s (20 steps in 1 s), b at the base step 0.01 s
    (100 steps); u of a bound inline to 1, k of b bound to 10 from resources/b.ssv."""
    loaded = ssp.load(_example(tmp_path, test_fmus))
    assert loaded.component("b").parameters == {"k": 10.0}
    assert loaded.component("a").parameters == {"u": 1.0}
    result = run(loaded)
    assert result.step_counts == {"a": 20, "b": 100}
    assert result.column("b.y")[-1] == 10.0


def _edit(folder: Path, old: str, new: str):
    path = folder / "SystemStructure.ssd"
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


BAD = [
    ('<ssd:Connection startElement="a"', '<ssd:Connection startElement="a"<', "not well-formed XML"),
    ('kind="input"><ssc:Real/>', 'kind="sideways"><ssc:Real/>', r"SystemStructure.ssd:11: does not follow the SSP 1.0 schema.*sideways"),
    ('source="resources/Gain.fmu"', 'source="resources/Missing.fmu"', r"FMU resources/Missing.fmu not found .*make fmus"),
    ('<ssd:Connector name="y" kind="output">', '<ssd:Connector name="z" kind="output">',
     r"SystemStructure.ssd:9: component 'a': connector 'z' is not a variable of Gain.fmu; valid names: hollow, k, u, y"),
    ('<ssd:Connector name="y" kind="output">', '<ssd:Connector name="y" kind="input">',
     r"connector 'y' has kind 'input' but the FMU variable's causality is 'output'"),
    ('<ssd:Connector name="u" kind="input"><ssc:Real/>', '<ssd:Connector name="u" kind="input"><ssc:Integer/>',
     r"connector 'u' is declared Integer but the FMU variable is Real"),
    ('endConnector="u"', 'endConnector="k"', r"'b' declares no connector 'k'|causality 'parameter'"),
    ('endElement="b" endConnector="u"', 'endElement="a" endConnector="u"/><ssd:Connection startElement="a" startConnector="y" endElement="a" endConnector="u"',
     r"SystemStructure.ssd:39: input a.u is driven twice"),
    ('<ssv:Parameter name="u">', '<ssv:Parameter name="gain">', r"parameter 'gain' is not a variable of Gain.fmu; valid parameters: hollow, k"),
    ('<ssv:Real value="1.0"/>', '<ssv:Integer value="1"/>', r"parameter 'u' = 1 is of type Integer but the FMU variable is Real"),
    ('<ssv:Real value="1.0"/>', '<ssv:Real value="one"/>', r"value 'one' is not a valid Real"),
    ('source="resources/b.ssv"', 'source="resources/c.ssv"', r"parameter file 'resources/c.ssv' not found"),
    ('<ssd:ParameterBinding source="resources/b.ssv"/>',
     '<ssd:ParameterBinding source="resources/b.ssv"><ssd:ParameterMapping source="m.ssm"/></ssd:ParameterBinding>',
     r"ParameterMapping is not supported"),
    ('<osp:StepSizeHint value="0.05"/>', '<osp:StepSizeHint value="fast"/>', r"StepSizeHint = 'fast' is not a number"),
]


@pytest.mark.parametrize("old, new, message", BAD, ids=[b[2][:40] for b in BAD])
def test_bad_scenario_gives_its_message(test_fmus, tmp_path, old, new, message):
    folder = _example(tmp_path, test_fmus)
    _edit(folder, old, new)
    with pytest.raises(SspError, match=message):
        ssp.load(folder)


def test_missing_scenario_and_wrong_kind_of_file(tmp_path):
    with pytest.raises(SspError, match="no such scenario"):
        ssp.load(tmp_path / "nowhere")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(SspError, match="not a scenario; valid are a folder, an .ssd file or an .ssp archive"):
        ssp.load(tmp_path / "notes.txt")
    (tmp_path / "bad.ssp").write_bytes(b"not a zip")
    with pytest.raises(SspError, match="must be a zip archive"):
        ssp.load(tmp_path / "bad.ssp")
    with zipfile.ZipFile(tmp_path / "empty.ssp", "w") as archive:
        archive.writestr("other.txt", "")
    with pytest.raises(SspError, match="no SystemStructure.ssd at its root"):
        ssp.load(tmp_path / "empty.ssp")


@pytest.mark.parametrize("text, message", [
    ("b.k", "expected Component.parameter=value"),
    ("c.k=1", r"no component 'c'; components: \['a', 'b'\]"),
    ("b.kk=1", "b has no variable 'kk'; valid parameters: hollow, k"),
    ("b.k=ten", "'ten' is not a valid Real for b.k"),
])
def test_bad_override_gives_its_message(test_fmus, tmp_path, text, message):
    loaded = ssp.load(_example(tmp_path, test_fmus))
    with pytest.raises(SspError, match=message):
        ssp.parse_override(loaded, text)


def test_override_is_typed_from_the_fmu(test_fmus, tmp_path):
    loaded = ssp.load(_example(tmp_path, test_fmus))
    assert ssp.parse_override(loaded, "b.k=2") == ("b", "k", 2.0)
    assert type(ssp.parse_override(loaded, "b.k=2")[2]) is float


def test_connector_missing_from_fmu_reported_with_kind(test_fmus):
    s = scenario([component(test_fmus, "g", "Gain", "0.1")])
    bad = dataclasses.replace(s, components=(dataclasses.replace(
        s.components[0], connectors=(Connector("y", "parameter", "Real"),)),))
    with pytest.raises(SspError, match="connector 'y' has kind 'parameter'"):
        ssp.check(bad)


def test_file_parameters_are_relative_to_the_scenario_and_travel_with_an_ssp(tmp_path):
    """A ``*_file`` String parameter is resolved against the .ssd on loading, written back
    relative to wherever the scenario is saved, and packed into an .ssp's resources/."""
    replay = Path(__file__).resolve().parent.parent / "scenarios" / "validation" / "replay_orbit_i79"
    original = ssp.load(replay)
    data = Path(original.component("Trajectory").parameters["replay_file"])
    assert data.is_absolute() and data.is_file()
    moved = ssp.save(original, tmp_path / "deeper" / "copy")
    written = re.search(r'name="replay_file">\s*<ssv:String value="([^"]+)"', moved.read_text())[1]
    assert not Path(written).is_absolute() and (moved.parent / written).resolve() == data
    # the copy outside the project names the project's FMUs: allowed explicitly
    assert ssp.load(moved.parent, allow_outside_sources=True).component("Trajectory").parameters["replay_file"] \
        == str(data)
    packed = ssp.save(original, tmp_path / "replay.ssp")
    with zipfile.ZipFile(packed) as archive:
        assert archive.read(f"resources/{data.name}") == data.read_bytes()
    unpacked = Path(ssp.load(packed).component("Trajectory").parameters["replay_file"])
    assert unpacked != data and unpacked.read_bytes() == data.read_bytes()


def test_the_run_seed_is_bound_in_the_file_and_a_binding_equal_to_it_follows_it(test_fmus, tmp_path):
    """save binds seed = the run seed on every FMU that takes one and leaves it free (a
    master that ignores insfmu:Run gets it too); load takes a binding equal to the run seed
    for the run seed (it follows another run seed), any other as fixed."""
    s = scenario([component(test_fmus, "free", "Counter", "0.5"), component(test_fmus, "fixed", "Counter", "0.5", {"seed": 4}),
                  component(test_fmus, "src", "Signal", "0.5")], seed=42, base_step=Fraction("0.5"))
    written = ssp.save(s, tmp_path / "seeds")
    root = etree.parse(str(written)).getroot()
    bound = {c.get("name"): [int(v.get("value")) for v in c.iterfind(
        ".//ssv:Parameter[@name='seed']/ssv:Integer", ssp.NSMAP)] for c in root.iterfind(".//ssd:Component", ssp.NSMAP)}
    assert bound == {"free": [42], "fixed": [4], "src": []}
    loaded = ssp.load(written)
    assert loaded.seed == 42 and loaded.component("free").parameters == {} and _same(loaded, s)
    result = run(dataclasses.replace(loaded, seed=43))  # insfmu run --seed 43
    assert result.column("free.seed_out")[0] == component_seed(43, "free")
    assert result.column("fixed.seed_out")[0] == component_seed(4, "fixed")


@pytest.mark.parametrize("seed", ["-1", "2147483648", "many"])
def test_a_run_seed_that_is_no_fmi_integer_is_refused(test_fmus, tmp_path, seed):
    folder = tmp_path / "seeds"
    ssp.save(scenario([component(test_fmus, "c", "Counter", "0.5")], seed=3), folder)
    _edit(folder, 'seed="3"', f'seed="{seed}"')
    with pytest.raises(SspError, match=rf"SystemStructure.ssd:\d+: DefaultExperiment: seed = '{seed}': give an "
                                       rf"integer in \[0, 2147483647\]"):
        ssp.load(folder)


SHIPPED = sorted((Path(__file__).resolve().parent.parent / "scenarios").rglob("*.ssd"))
ALGORITHM = "ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']" \
            "/osp:Algorithm/osp:FixedStepAlgorithm"


def _steps(ssd: Path) -> tuple[Fraction | None, list[Fraction]]:
    """The baseStepSize libcosim reads (None: none) and the components' step size hints."""
    root = etree.parse(str(ssd)).getroot()
    fixed = root.find(ALGORITHM, ssp.NSMAP)
    hints = [Fraction(h.get("value")) for h in root.iterfind(
        "ssd:System/ssd:Elements/ssd:Component/ssd:Annotations/ssc:Annotation/osp:StepSizeHint", ssp.NSMAP)]
    return None if fixed is None else Fraction(fixed.get("baseStepSize")), hints


def _gcd(steps: list[Fraction]) -> Fraction:
    denominator = math.lcm(*(s.denominator for s in steps))
    return Fraction(math.gcd(*(int(s * denominator) for s in steps)), denominator)


@pytest.mark.parametrize("ssd", SHIPPED, ids=[p.parent.name for p in SHIPPED])
def test_every_shipped_scenario_declares_the_base_step_libcosim_reads(ssd):
    base, hints = _steps(ssd)
    assert base is not None and hints and base == _gcd(hints)


def test_save_writes_the_base_step_even_when_the_scenario_leaves_it_to_the_steps(test_fmus, tmp_path):
    s = scenario([component(test_fmus, "a", "Gain", "0.01"), component(test_fmus, "b", "Gain", "0.015")])
    assert s.base_step is None and {p.parent.name for p in SHIPPED} >= {"aldebaran", "trajectory", "replay_orbit_i79"}
    assert _steps(ssp.save(s, tmp_path / "gcd")) == (Fraction("0.005"), [Fraction("0.01"), Fraction("0.015")])
    with pytest.raises(SspError, match="cannot write the base step libcosim needs: no step size"):
        ssp.save(scenario([component(test_fmus, "a", "Gain")]), tmp_path / "none")


def test_export_refuses_two_files_of_one_name(test_fmus, tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(test_fmus / "Gain.fmu", other / "Gain.fmu")
    s = scenario([component(test_fmus, "a", "Gain", "0.1"), component(other, "b", "Gain", "0.1")])
    with pytest.raises(SspError, match=rf"two files would be resources/Gain.fmu in the archive: {test_fmus}/Gain.fmu "
                                       rf"and {other}/Gain.fmu; give them different names"):
        ssp.export(s, tmp_path / "clash.ssp")
    assert not (tmp_path / "clash.ssp").exists()


# -- .ssp limits and FMU sources (issue 15, bounded resources) --------------------------
def _archive(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return path


def _unpacked_folders() -> list[Path]:
    from insfmu.cosim import scratch
    return sorted(scratch.root().glob("ssp_*"))


def test_a_zip_bomb_is_refused_before_anything_is_unpacked(tmp_path):
    """A member of 64 MiB of zeros deflates to 64 KiB (1000 times): refused from the
    archive's directory, nothing written."""
    bomb = _archive(tmp_path / "bomb.ssp", {"SystemStructure.ssd": b"<x/>", "resources/zeros.bin": bytes(64 * 2**20)})
    before = _unpacked_folders()
    with pytest.raises(SspError, match=r"bomb.ssp: member 'resources/zeros.bin' would expand \d+ times "
                                       r"\(\d+ to 67108864 bytes\); at most 100 times for a member above 1 MiB"):
        ssp.load(bomb)
    assert _unpacked_folders() == before


def test_an_archive_of_too_many_members_or_bytes_is_refused(tmp_path, monkeypatch):
    many = _archive(tmp_path / "many.ssp", {"SystemStructure.ssd": b"<x/>",
                                            **{f"resources/{k}.txt": b"" for k in range(1000)}})
    with pytest.raises(SspError, match="many.ssp: 1001 members in the archive; at most 1000 are unpacked"):
        ssp.load(many)
    monkeypatch.setattr(ssp, "ARCHIVE_MAX_BYTES", 2**20)   # the shipped limit is 512 MiB: too slow to write here
    big = _archive(tmp_path / "big.ssp", {"SystemStructure.ssd": b"<x/>", "resources/data.csv": os.urandom(2**20)})
    with pytest.raises(SspError, match=r"big.ssp: the archive would unpack to 1.0 MiB; at most 1 MiB are unpacked"):
        ssp.load(big)


def test_the_shipped_scenario_as_an_ssp_is_within_the_limits(tmp_path):
    packed = ssp.save(ssp.load(Path(__file__).resolve().parent.parent / "scenarios" / "aldebaran"),
                      tmp_path / "aldebaran.ssp")
    loaded = ssp.load(packed)
    assert [c.source.name for c in loaded.components][:2] == ["Trajectory.fmu", "Mount.fmu"]
    assert loaded.origin == packed / "SystemStructure.ssd"   # messages name the archive, not its unpacked copy


def test_an_fmu_outside_the_scenario_folder_is_refused_unless_allowed(test_fmus, tmp_path, capsys):
    """The test FMUs lie in <session tmp>/fmus/test: inside a fmus/ folder above tmp_path,
    allowed; a copy of the FMU in another folder above is not."""
    elsewhere = tmp_path.parent / f"{tmp_path.name}_elsewhere"
    elsewhere.mkdir()
    (elsewhere / "Signal.fmu").write_bytes((test_fmus / "Signal.fmu").read_bytes())
    s = scenario([component(elsewhere, "src", "Signal", "0.5", outputs=("y",))], stop="1")
    folder = ssp.save(s, tmp_path / "s").parent
    assert main(["validate", str(folder)]) == 2
    error = capsys.readouterr().err
    assert f"component 'src': FMU source '../../{elsewhere.name}/Signal.fmu' is {elsewhere / 'Signal.fmu'}, outside " \
           f"the scenario's folder and any fmus/ folder above it; an FMU is code this process runs: put it there, " \
           f"or allow it with --allow-outside-sources" in error
    assert main(["validate", str(folder), "--allow-outside-sources"]) == 0
    inside = ssp.save(scenario([component(test_fmus, "src", "Signal", "0.5", outputs=("y",))], stop="1"),
                      tmp_path / "t").parent
    assert main(["validate", str(inside)]) == 0


def test_an_ssp_whose_fmu_lies_outside_the_archive_is_refused(test_fmus, tmp_path):
    s = scenario([component(test_fmus, "src", "Signal", "0.5", outputs=("y",))], stop="1")
    text = ssp._text(ssp.to_xml(s, {"src": str(test_fmus / "Signal.fmu")}))
    archive = _archive(tmp_path / "outside.ssp", {"SystemStructure.ssd": text})
    with pytest.raises(SspError, match=r"component 'src': FMU source '.*/Signal.fmu' is .*, outside the scenario's "
                                       r"archive; an FMU is code this process runs"):
        ssp.load(archive)
