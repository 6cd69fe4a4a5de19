"""One SSP file, two masters: libcosim (libcosimpy) and ours step the same FMUs alike.

libcosim's fixed-step algorithm sets every input from the values at the start of the
step: it is our Jacobi mode (our Gauss-Seidel default reads the source one base step
later, after it has stepped). Seeds: libcosim names an instance after its SSP component,
fmpy's simulate_fmu after the model identifier; each FMU draws from
component_seed(seed, instance name), the scenario binding seed (insfmu.fmi.seeding)."""
import dataclasses
import math
import shutil
import zipfile
from fractions import Fraction
from pathlib import Path

import fmpy
import pytest
from conftest import component, scenario
from test_sensor_chain import chain_links

from insfmu.cli import main
from insfmu.cosim import ssp
from insfmu.cosim.master import run
from insfmu.cosim.scenario import Connector
from insfmu.fmi.seeding import component_seed

libcosimpy = pytest.importorskip("libcosimpy")
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402


def test_libcosim_and_insfmu_run_our_ssp_alike(test_fmus, tmp_path):
    folder = tmp_path / "system"
    (folder / "resources").mkdir(parents=True)
    for name in ("Signal", "Counter"):
        shutil.copy(test_fmus / f"{name}.fmu", folder / "resources")
    fmus = folder / "resources"
    s = scenario([component(fmus, "src", "Signal", "0.01", {"omega": 3.0}, outputs=("y",)),
                  component(fmus, "slow", "Counter", "0.25", inputs=("u",))],
                 ["src.y -> slow.u"], "1", base_step=Fraction("0.01"))
    ssp.save(s, folder)
    loaded = ssp.load(folder)
    ours, gauss_seidel = run(loaded, jacobi=True), run(loaded)

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(folder))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.simulate_until(10 ** 9)  # 1 s in nanoseconds
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index["slow"])}
    steps = observer.last_integer_values(index["slow"], [refs["n"]])[0]
    seen = observer.last_real_values(index["slow"], [refs["seen"]])[0]

    assert steps == ours.column("slow.n")[-1] == 4
    assert seen == pytest.approx(ours.column("slow.seen")[-1], abs=1e-12)
    assert seen == pytest.approx(math.sin(3.0 * 0.75), abs=1e-12)
    # the slower Counter samples its faster source at its own step start under Gauss-Seidel
    # too (insfmu/cosim/schedule.py), as libcosim does: the value of 0.75 s, not 0.76 s
    assert gauss_seidel.column("slow.seen")[-1] == pytest.approx(math.sin(3.0 * 0.75), abs=1e-12)


def _libcosim_last_values(folder, stop: float, wanted: dict[str, list[str]]) -> dict[str, float]:
    """libcosim's values of ``{component: [variables]}`` at ``stop`` [s] of the scenario at ``folder``."""
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(folder))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.simulate_until(round(stop * 1e9))
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    values = {}
    for name, variables in wanted.items():
        refs = {v.name.decode(): v for v in execution.slave_variables(index[name])}
        for variable in variables:
            read = observer.last_integer_values if refs[variable].type == 1 else observer.last_real_values
            values[f"{name}.{variable}"] = read(index[name], [refs[variable].reference])[0]
    return values


def _declared(s):
    """``s`` with every connected variable declared as a connector of its component."""
    components = []
    for c in s.components:
        variables = {v.name: v for v in ssp.model_description(c.source).modelVariables}
        used = dict.fromkeys([k.start_connector for k in s.connections if k.start_element == c.name]
                             + [k.end_connector for k in s.connections if k.end_element == c.name])
        components.append(dataclasses.replace(c, connectors=tuple(
            Connector(n, variables[n].causality, variables[n].type) for n in used)))
    return dataclasses.replace(s, components=tuple(components))


@pytest.fixture(scope="module")
def seeded(product_fmus, tmp_path_factory):
    """A folder scenario of two ImuSensors and a Gnss fed by the truth, 0–2 s, run seed
    20140601 (bound in the file), its FMUs outside the folder."""
    unquantised = {"gyro_lsb_rad": 0.0, "accel_lsb_m_s": 0.0}
    components = [component(product_fmus, "Trajectory", "Trajectory", "0.005"),
                  component(product_fmus, "Mount", "Mount", "0.005"),
                  component(product_fmus, "ImuA", "ImuSensor", "0.005", dict(unquantised)),
                  component(product_fmus, "ImuB", "ImuSensor", "0.005", dict(unquantised)),
                  component(product_fmus, "Gnss", "Gnss", "0.005", {"outages": ""})]
    links = chain_links(("ImuA", "ImuB")) + ["Trajectory.t -> Gnss.t"] + [
        f"Trajectory.{v}[{k}] -> Gnss.{v}[{k}]" for v in ("r_i", "v_i") for k in (1, 2, 3)]
    return ssp.save(_declared(scenario(components, links, "2", seed=20140601)),
                    tmp_path_factory.mktemp("seeded") / "system").parent


def _libcosim_draws_what_our_master_draws(path) -> None:
    """Under libcosim (instance name = component name, seed from the file's binding) each
    seeded FMU of :func:`seeded` at ``path`` draws what it draws under our master's Jacobi
    run, and the two ISAs draw different errors."""
    ours = run(ssp.load(path), jacobi=True)
    theirs = _libcosim_last_values(path, 2.0, {"ImuA": ["dtheta[1]", "dv[3]", "t"], "ImuB": ["dtheta[1]", "dv[3]"],
                                               "Gnss": ["fix_r_i[1]", "fix_v_i[2]", "fix_t", "fix_count"]})
    assert ours.time[-1] == 2.0 and theirs["Gnss.fix_count"] == 2 and theirs["ImuA.t"] == 1.99
    for name in ("Gnss.fix_r_i[1]", "Gnss.fix_v_i[2]", "Gnss.fix_t"):  # inputs alike bit for bit: equal
        assert theirs[name] == ours.column(name)[-1], name
    for name in ("ImuA.dtheta[1]", "ImuA.dv[3]", "ImuB.dtheta[1]", "ImuB.dv[3]"):
        # libcosim's step times (integer nanoseconds) differ from ours in the last bit: the
        # truth does too, by 1e-13 relative, where the two ISAs' outputs differ by percents
        assert theirs[name] == pytest.approx(ours.column(name)[-1], rel=1e-9, abs=0), name
    for variable in ("dtheta[1]", "dv[3]"):
        a, b = theirs[f"ImuA.{variable}"], theirs[f"ImuB.{variable}"]
        assert abs(a - b) > 1e-4 * abs(a), variable


def test_libcosim_gives_each_instance_the_streams_our_master_gives_it(seeded):
    _libcosim_draws_what_our_master_draws(seeded)


def test_an_exported_ssp_runs_alike_under_insfmu_and_libcosim(seeded, tmp_path):
    archive = tmp_path / "seeded.ssp"
    assert main(["export", str(seeded), str(archive)]) == 0
    with zipfile.ZipFile(archive) as packed:
        assert packed.namelist() == ["SystemStructure.ssd", "resources/Gnss.fmu", "resources/ImuSensor.fmu",
                                     "resources/Mount.fmu", "resources/Trajectory.fmu"]
    _libcosim_draws_what_our_master_draws(archive)


def test_fmpy_names_the_instance_after_the_model(test_fmus):
    """fmpy.simulate_fmu: instance name = model identifier, seed = its start value unless given."""
    for given, seed in (({}, 0), ({"seed": 5}, 5)):
        result = fmpy.simulate_fmu(str(test_fmus / "Counter.fmu"), start_values=given, stop_time=1.0,
                                   output=["seed_out"])
        assert set(result["seed_out"]) == {component_seed(seed, "Counter")}


def _libcosim_values(source: str, times: tuple[float, ...], names: dict[str, list[str]]) -> list[dict]:
    """libcosim's last values of ``names`` (component → variables) at each of ``times``."""
    execution = CosimExecution.from_ssp_file(source)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    found = []
    for t in times:
        assert execution.simulate_until(round(t * 1e9))
        values = {}
        for slave, variables in names.items():
            refs = {v.name.decode(): v.reference for v in execution.slave_variables(index[slave])}
            read = observer.last_real_values(index[slave], [refs[v] for v in variables])
            values.update({f"{slave}.{v}": x for v, x in zip(variables, read)})
        found.append(values)
    return found


def test_the_aldebaran_chain_runs_in_libcosim_as_under_insfmu_jacobi(tmp_path):
    """scenarios/aldebaran over 0–60 s under libcosim, from its folder and exported as one
    .ssp, against ``insfmu run --jacobi`` (libcosim's fixed-step algorithm is Jacobi) on every
    Real output of the Trajectory and the Strapdown at 30 and 60 s. Tolerance 1e-12 relative
    (1e-9 absolute for values near zero): libcosim keeps time in integer nanoseconds and
    hands doStep n·5e6 ns / 1e9, our master t0 + n·h; the two differ by an ulp at some steps,
    which the truth's polynomials carry into the last digits (measured: 5 ulp of v_i at 10 s)."""
    folder = Path(__file__).resolve().parent.parent / "scenarios" / "aldebaran"
    scenario = ssp.load(folder)
    ours = run(dataclasses.replace(scenario, stop_time=Fraction(60), output_interval=Fraction(30)), jacobi=True)
    names = {c: sorted({name.split(".", 1)[1] for name in ours.columns if name.startswith(c + ".")
                        and not name.endswith(("fixes_used", "velocity_updates", "loop_iterations", "fix_count"))})
             for c in ("Trajectory", "Strapdown")}
    archive = tmp_path / "aldebaran.ssp"
    ssp.export(scenario, archive)
    log_output_level(CosimLogLevel.ERROR)
    for source in (str(folder), str(archive)):
        theirs = _libcosim_values(source, (30.0, 60.0), names)
        for t, values in zip((30.0, 60.0), theirs):
            row = ours.time.tolist().index(t)   # a Jacobi run has rows 4 ticks later too
            for name, value in values.items():
                assert value == pytest.approx(ours.column(name)[row], rel=1e-12, abs=1e-9), (source, name, t)
        assert theirs[1]["Strapdown.t"] == pytest.approx(60.0 - 4 * 0.005, abs=1e-9)   # four blocks, a step each


def test_the_default_scenario_draws_alike_under_libcosim():
    """scenarios/aldebaran as shipped (the run seed bound in the file) over 0–2 s: the
    ISA's outputs and the navigation under libcosim are our master's Jacobi run's, not
    those of another run seed (the quantised increments hide it; the temperature reading
    and the attitude errors show it)."""
    folder = Path(__file__).resolve().parent.parent / "scenarios" / "aldebaran"
    window = dataclasses.replace(ssp.load(folder), stop_time=Fraction(2), recorded=())
    ours, other_seed = run(window, jacobi=True), run(dataclasses.replace(window, seed=window.seed + 1), jacobi=True)
    isa = [f"{s}[{k}]" for s in ("dtheta", "dv") for k in (1, 2, 3)] + ["temperature_measured", "t"]
    theirs = _libcosim_last_values(folder, 2.0, {"ImuSensor": isa, "Strapdown": ["r_i[1]", "v_i[2]", "q_bi[2]", "t"]})
    assert theirs["ImuSensor.t"] == ours.column("ImuSensor.t")[-1] == 1.99  # two Jacobi delays after the truth
    assert theirs["Strapdown.t"] == ours.column("Strapdown.t")[-1]
    for name, value in theirs.items():
        assert value == pytest.approx(ours.column(name)[-1], rel=1e-9, abs=0), name
    for name in ("ImuSensor.temperature_measured", "Strapdown.q_bi[2]"):
        assert abs(theirs[name] - other_seed.column(name)[-1]) > 1e-3 * abs(theirs[name]), name
