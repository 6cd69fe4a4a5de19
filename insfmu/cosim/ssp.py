"""Scenarios as SSP 1.0: read and write ``.ssd`` (+ ``.ssv``), as a folder, a bare ``.ssd``
or a zipped ``.ssp``; validate against the SSP 1.0 schemas that fmpy ships, then against
the FMUs' model descriptions.

What the reader understands (everything else the schema allows is refused by name):

* one ``<ssd:System>`` of ``<ssd:Component>`` FMUs (no nested systems, signal
  dictionaries or parameter mappings);
* ``<ssd:Connectors>`` and ``<ssd:Connections>`` between them;
* ``<ssd:ParameterBindings>``: inline ``<ssd:ParameterValues>`` or an ``.ssv`` file
  (``source``, relative to the ``.ssd``), with an optional ``prefix``; later bindings win;
  a String parameter whose name ends in ``_file`` (e.g. the Trajectory's ``replay_file``)
  is a path relative to the ``.ssd``, made absolute on loading and relative again (or
  copied into ``resources/`` of an ``.ssp``) on saving, so a scenario runs from any
  working directory;
* the step of a component in the annotation libcosim reads
  (``com.opensimulationplatform`` / ``<osp:StepSizeHint value=…>``), the base step in
  the DefaultExperiment's ``<osp:FixedStepAlgorithm baseStepSize=…>`` (else the greatest
  common divisor of the steps; :func:`save` always writes it: libcosim needs it), so one
  file runs unchanged under libcosimpy and under :mod:`insfmu.cosim.master`;
* our own run settings in an ``org.insfmu`` annotation of the DefaultExperiment:
  ``<insfmu:Run seed="…" outputInterval="…"><insfmu:Record variables="A.x B.*"/></insfmu:Run>``;
  the run seed (0 … 2**31 − 1) goes to every FMU's Integer parameter ``seed``
  (:mod:`insfmu.fmi.seeding`): :func:`save` binds it on every component that leaves it free,
  for masters that ignore this annotation, and :func:`load` takes a ``seed`` binding equal
  to the run seed for the run seed (left free: it follows ``--seed`` and the batch's
  lanes), any other for a fixed one.

Public: :func:`load`, :func:`save`, :func:`check`, :func:`parse_override`, :class:`SspError`.
"""
from __future__ import annotations

import dataclasses
import os
import shutil
import zipfile
from fractions import Fraction
from functools import lru_cache
from pathlib import Path, PurePosixPath

import fmpy
from lxml import etree

from insfmu.cosim import scratch
from insfmu.cosim.atomic import atomic_write
from insfmu.cosim.scenario import Component, Connection, Connector, Scenario, Value, recorded_outputs
from insfmu.cosim.schedule import ScheduleError, base_step
from insfmu.fmi.seeding import MAX_SEED, takes_run_seed
from insfmu.fmi.ssv import (
    SSP_TYPES, SSV, SSV_NS, ParameterSetError, format_value, parse_parameter_set, read_parameter_set)

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
INSFMU_NS = "https://github.com/insfmu/SSP/Annotations"
OSP_TYPE, INSFMU_TYPE = "com.opensimulationplatform", "org.insfmu"
SSD, SSC, OSP, INSFMU = (f"{{{ns}}}" for ns in (SSD_NS, SSC_NS, OSP_NS, INSFMU_NS))
NSMAP = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS, "insfmu": INSFMU_NS}
SCHEMA_DIR = Path(fmpy.__file__).parent / "ssp" / "schema"
#: SSP connector kind → FMI causalities it may stand for
KIND_CAUSALITY = {"input": {"input"}, "output": {"output"}, "parameter": {"parameter"},
                  "calculatedParameter": {"calculatedParameter"}}


class SspError(ValueError):
    """A scenario that cannot be run; the message says where, what and what would be valid."""


@lru_cache(maxsize=None)
def _schema(name: str) -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(SCHEMA_DIR / name)))


@lru_cache(maxsize=64)
def _model(path: Path, mtime: float):
    return fmpy.read_model_description(str(path))


def model_description(path: Path):
    """The FMU's model description (cached while the file is unchanged)."""
    return _model(Path(path), Path(path).stat().st_mtime)


def _at(path: Path, element) -> str:
    return f"{path}:{element.sourceline}"


# -- reading ---------------------------------------------------------------------------
def _locate(path: Path) -> Path:
    """The ``.ssd`` file of a folder, a bare ``.ssd`` or a zipped ``.ssp``."""
    if not path.exists():
        raise SspError(f"{path}: no such scenario (give a folder with SystemStructure.ssd, an .ssd or an .ssp)")
    if path.is_dir():
        if (path / "SystemStructure.ssd").is_file():
            return path / "SystemStructure.ssd"
        found = sorted(path.glob("*.ssd"))
        if len(found) != 1:
            raise SspError(f"{path}: a scenario folder needs SystemStructure.ssd or exactly one .ssd file "
                           f"(found {[f.name for f in found]})")
        return found[0]
    if path.suffix == ".ssp":
        return _extracted(path) / "SystemStructure.ssd"
    if path.suffix != ".ssd":
        raise SspError(f"{path}: not a scenario; valid are a folder, an .ssd file or an .ssp archive")
    return path


#: what an ``.ssp`` may unpack to, checked on its directory before anything is extracted:
#: at most this many members (six FMUs, their parameter files and data are a few dozen)
ARCHIVE_MAX_MEMBERS = 1000
#: at most this many bytes in all, uncompressed (the shipped chain is 9 MB; a replay file
#: of a whole mission at 1 kHz is under 100 MB)
ARCHIVE_MAX_BYTES = 512 * 2**20
#: a member above ARCHIVE_RATIO_FLOOR bytes may expand at most this many times its
#: compressed size: FMUs are zip files already (about 1:1), XML and CSV text compresses
#: 3 to 20 times; a zip bomb expands a thousand times and more
ARCHIVE_MAX_RATIO = 100
ARCHIVE_RATIO_FLOOR = 2**20


def _extracted(path: Path) -> Path:
    """The folder (in the process's scratch root, :mod:`insfmu.cosim.scratch`) where the ``.ssp``
    ``path`` is unpacked, after its directory passed :func:`_check_archive`."""
    if not zipfile.is_zipfile(path):
        raise SspError(f"{path}: an .ssp must be a zip archive with SystemStructure.ssd at its root")
    folder = None
    try:
        with zipfile.ZipFile(path) as archive:
            _check_archive(path, archive)
            folder = scratch.folder("ssp_")
            archive.extractall(folder)   # zipfile writes no more than each member's declared size
    except (zipfile.BadZipFile, OSError, EOFError) as error:
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)
        raise SspError(f"{path}: cannot unpack the archive: {error}") from None
    return folder


def _check_archive(path: Path, archive: zipfile.ZipFile) -> None:
    """Refuse an archive above the limits ``ARCHIVE_*`` (member count, total size, a
    member's compression ratio) or without ``SystemStructure.ssd`` at its root."""
    members = archive.infolist()
    if len(members) > ARCHIVE_MAX_MEMBERS:
        raise SspError(f"{path}: {len(members)} members in the archive; at most {ARCHIVE_MAX_MEMBERS} are unpacked")
    total = sum(m.file_size for m in members)
    if total > ARCHIVE_MAX_BYTES:
        raise SspError(f"{path}: the archive would unpack to {total / 2**20:.1f} MiB; at most "
                       f"{ARCHIVE_MAX_BYTES / 2**20:.0f} MiB are unpacked")
    for m in members:
        if m.file_size > ARCHIVE_RATIO_FLOOR and m.file_size > ARCHIVE_MAX_RATIO * max(m.compress_size, 1):
            raise SspError(f"{path}: member {m.filename!r} would expand {m.file_size / max(m.compress_size, 1):.0f} "
                           f"times ({m.compress_size} to {m.file_size} bytes); at most {ARCHIVE_MAX_RATIO} times "
                           f"for a member above {ARCHIVE_RATIO_FLOOR / 2**20:.0f} MiB (a zip bomb?)")
    if "SystemStructure.ssd" not in archive.namelist():
        raise SspError(f"{path}: the archive has no SystemStructure.ssd at its root")


def _parse(path: Path, schema: str):
    try:
        tree = etree.parse(str(path))
    except etree.XMLSyntaxError as error:
        raise SspError(f"{path}:{error.lineno}: not well-formed XML: {error.msg}") from None
    validator = _schema(schema)
    if not validator.validate(tree):
        first = validator.error_log[0]
        raise SspError(f"{path}:{first.line}: does not follow the SSP 1.0 schema: {first.message}")
    return tree.getroot()


def _time(text: str | None, where: str, what: str) -> Fraction | None:
    if text is None:
        return None
    try:
        value = Fraction(text)
    except ValueError:
        raise SspError(f"{where}: {what} = {text!r} is not a number") from None
    return value


def _annotation(element, kind: str):
    annotations = element.find(f"{SSD}Annotations")
    if annotations is None:
        return None
    for annotation in annotations.findall(f"{SSC}Annotation"):
        if annotation.get("type") == kind:
            return annotation
    return None


def _bindings(path: Path, component, name: str) -> dict[str, Value]:
    values: dict[str, Value] = {}
    bindings = component.find(f"{SSD}ParameterBindings")
    for binding in [] if bindings is None else bindings.findall(f"{SSD}ParameterBinding"):
        where = f"{_at(path, binding)}: component {name!r}, ParameterBinding"
        if binding.find(f"{SSD}ParameterMapping") is not None:
            raise SspError(f"{where}: ParameterMapping is not supported; bind the FMU's variable names directly")
        inline = binding.find(f"{SSD}ParameterValues")
        source = binding.get("source")
        try:
            if inline is not None:
                sets = inline.findall(f"{SSV}ParameterSet")
                if len(sets) != 1:
                    raise SspError(f"{where}: ParameterValues must hold one ssv:ParameterSet")
                bound = parse_parameter_set(etree.ElementTree(sets[0]).getroot(), where)
            elif source is not None:
                ssv_path = path.parent / source
                if not ssv_path.is_file():
                    raise SspError(f"{where}: parameter file {source!r} not found (looked at {ssv_path})")
                _parse(ssv_path, "SystemStructureParameterValues.xsd")
                bound = read_parameter_set(ssv_path)
            else:
                raise SspError(f"{where}: needs a source .ssv file or inline ParameterValues")
        except ParameterSetError as error:
            raise SspError(str(error)) from None
        prefix = binding.get("prefix", "")
        values.update({prefix + key: value for key, value in bound.items()})
    return values


def is_file_parameter(name: str, value: Value) -> bool:
    """A String parameter naming a file (its name ends in ``_file``), not empty."""
    return name.endswith("_file") and isinstance(value, str) and bool(value)


def _files_resolved(parameters: dict[str, Value], base: Path) -> dict[str, Value]:
    return {name: str((base / value).resolve()) if is_file_parameter(name, value) else value
            for name, value in parameters.items()}


def _files_rewritten(scenario: Scenario, rewrite) -> Scenario:
    """``scenario`` with every file parameter's path passed through ``rewrite``."""
    return dataclasses.replace(scenario, components=tuple(
        dataclasses.replace(c, parameters={n: rewrite(v) if is_file_parameter(n, v) else v
                                           for n, v in c.parameters.items()})
        for c in scenario.components))


def load(path: str | Path, allow_outside_sources: bool = False, fmus: str | Path | None = None) -> Scenario:
    """Read and check the scenario at ``path`` (folder, ``.ssd`` or ``.ssp``); its FMUs
    must lie where :func:`source_roots` says unless ``allow_outside_sources``. With
    ``fmus``, a folder, each component's FMU is the file of its source's name in that
    folder instead (the FMUs built elsewhere: ``--fmus DIR``)."""
    ssd = _locate(Path(path))
    if fmus is not None and not Path(fmus).is_dir():
        raise SspError(f"--fmus {fmus}: not a folder; give the folder that holds the built FMUs "
                       f"(make fmus writes them to fmus/ of the insfmu checkout)")
    root = _parse(ssd, "SystemStructureDescription.xsd")
    system = root.find(f"{SSD}System")
    if system.find(f"{SSD}Elements/{SSD}System") is not None:
        raise SspError(f"{_at(ssd, system)}: nested systems are not supported; flatten them into one System")
    if system.find(f"{SSD}SignalDictionaries") is not None:
        raise SspError(f"{_at(ssd, system)}: signal dictionaries are not supported")
    components = []
    elements = system.find(f"{SSD}Elements")
    for element in [] if elements is None else elements:
        if not isinstance(element.tag, str):
            continue  # a comment
        name = element.get("name")
        where = f"{_at(ssd, element)}: component {name!r}"
        if element.tag != f"{SSD}Component":
            raise SspError(f"{where}: <{etree.QName(element).localname}> is not supported; only FMU Components")
        if element.get("type", "application/x-fmu-sharedlibrary") != "application/x-fmu-sharedlibrary":
            raise SspError(f"{where}: type {element.get('type')!r} is not supported; only "
                           f"application/x-fmu-sharedlibrary")
        source = element.get("source")
        connectors = []
        for connector in element.findall(f"{SSD}Connectors/{SSD}Connector"):
            typed = [c for c in connector if isinstance(c.tag, str) and c.tag.startswith(SSC)]
            kind = etree.QName(typed[0]).localname if typed else "Real"
            connectors.append(Connector(connector.get("name"), connector.get("kind"), kind))
        hint = _annotation(element, OSP_TYPE)
        step_element = None if hint is None else hint.find(f"{OSP}StepSizeHint")
        step = None if step_element is None else _time(step_element.get("value"), where, "StepSizeHint")
        file = (ssd.parent / source) if fmus is None else Path(fmus) / PurePosixPath(source).name
        components.append(Component(name=name, source=file.resolve(), source_text=source,
                                    step=step, parameters=_files_resolved(_bindings(ssd, element, name), ssd.parent),
                                    connectors=tuple(connectors), line=element.sourceline))
    connections = tuple(
        Connection(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"),
                   line=c.sourceline)
        for c in system.findall(f"{SSD}Connections/{SSD}Connection"))
    experiment = root.find(f"{SSD}DefaultExperiment")
    start, stop, base, interval, seed, recorded = Fraction(0), None, None, None, 0, ()
    if experiment is not None:
        where = f"{_at(ssd, experiment)}: DefaultExperiment"
        start = _time(experiment.get("startTime"), where, "startTime") or Fraction(0)
        stop = _time(experiment.get("stopTime"), where, "stopTime")
        osp = _annotation(experiment, OSP_TYPE)
        fixed = None if osp is None else osp.find(f"{OSP}Algorithm/{OSP}FixedStepAlgorithm")
        if fixed is not None:
            base = _time(fixed.get("baseStepSize"), where, "baseStepSize")
        ours = _annotation(experiment, INSFMU_TYPE)
        run = None if ours is None else ours.find(f"{INSFMU}Run")
        if run is not None:
            interval = _time(run.get("outputInterval"), where, "outputInterval")
            try:
                seed = int(run.get("seed", "0"))
            except ValueError:
                seed = -1
            if not 0 <= seed <= MAX_SEED:
                raise SspError(f"{where}: seed = {run.get('seed')!r}: give an integer in [0, {MAX_SEED}] "
                               f"(the FMUs' parameter seed is an FMI Integer)")
            record = run.find(f"{INSFMU}Record")
            if record is not None:
                recorded = tuple(record.get("variables", "").split())
    if not allow_outside_sources:
        roots = source_roots(Path(path), ssd)
        _check_sources(ssd, components, roots + [Path(fmus).resolve()] if fmus is not None else roots)
    scenario = Scenario(name=root.get("name"), components=_run_seed_freed(components, seed), connections=connections,
                        start_time=start, stop_time=stop, base_step=base, output_interval=interval,
                        seed=seed, recorded=recorded, origin=_origin(Path(path), ssd))
    check(scenario)
    return scenario


def _origin(path: Path, ssd: Path) -> Path:
    """Where messages say the scenario is: its ``.ssd``, or for an ``.ssp`` the archive's
    ``SystemStructure.ssd`` (``x.ssp/SystemStructure.ssd``: the unpacked copy is gone
    when the process is)."""
    return path / "SystemStructure.ssd" if path.suffix == ".ssp" else ssd


def source_roots(path: Path, ssd: Path) -> list[Path]:
    """The folders a scenario's FMU sources must lie in. An FMU is code that the process
    loads and runs, so a scenario may not name any file on the machine: an ``.ssp``'s FMUs
    lie in the archive; a folder's or an ``.ssd``'s in its own folder, or in a folder
    ``fmus/`` of one of the folders above it — the project's layout, where
    ``scenarios/aldebaran`` names ``../../fmus/Trajectory.fmu`` and ``make fmus`` builds
    them, so a scenario inside a project runs the FMUs built in that project, and one
    copied elsewhere (or downloaded) runs its own or none."""
    folder = ssd.parent.resolve()
    if path.suffix == ".ssp":
        return [folder]
    return [folder, *(above / "fmus" for above in folder.parents)]


def _check_sources(ssd: Path, components: list[Component], roots: list[Path]) -> None:
    """Every component's FMU lies in one of ``roots``; else :class:`SspError` naming it."""
    for c in components:
        if not any(c.source.is_relative_to(r) for r in roots):
            raise SspError(f"{ssd}:{c.line}: component {c.name!r}: FMU source {c.source_text!r} is {c.source}, "
                           f"outside the scenario's {'archive' if len(roots) == 1 else 'folder'}"
                           f"{'' if len(roots) == 1 else ' and any fmus/ folder above it'}; an FMU is code this "
                           f"process runs: put it there, or allow it with --allow-outside-sources")


def _run_seed_freed(components: list[Component], seed: int) -> tuple[Component, ...]:
    """The components with a bound ``seed`` equal to the run seed left free: that binding
    is the run seed (:func:`save` writes it for masters that ignore our annotation), and
    follows ``--seed`` and the batch's lanes; another bound value stays fixed."""
    return tuple(dataclasses.replace(c, parameters={
        k: v for k, v in c.parameters.items() if not (k == "seed" and type(v) is int and v == seed)})
        for c in components)


# -- semantic check --------------------------------------------------------------------
def _fmu_variables(component: Component, where: str) -> dict:
    if not component.source.is_file():
        raise SspError(f"{where}: FMU {component.source_text or component.source} not found "
                       f"(looked at {component.source}); build the FMUs (`make fmus` in the insfmu checkout, "
                       f"or `insfmu build --dest DIR`) and, for a scenario that is not where its sources say, "
                       f"name their folder with --fmus DIR")
    try:
        model = model_description(component.source)
    except Exception as error:
        raise SspError(f"{where}: {component.source} is not a readable FMU: {error}") from None
    if model.coSimulation is None:
        raise SspError(f"{where}: {component.source} is not a co-simulation FMU")
    binary = f"binaries/{fmpy.platform}/{model.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"
    with zipfile.ZipFile(component.source) as archive:
        if binary not in archive.namelist():
            raise SspError(f"{where}: {component.source} has no binary for this platform ({binary}); it holds "
                           f"{[n for n in archive.namelist() if n.startswith('binaries/') and not n.endswith('/')]}")
    return {v.name: v for v in model.modelVariables}


def check(scenario: Scenario) -> None:
    """Every element, connector, connection and parameter exists in the FMUs' model
    descriptions with a compatible type and causality; raises :class:`SspError`."""
    origin = scenario.origin or "<scenario>"
    names = [c.name for c in scenario.components]
    if not names:
        raise SspError(f"{origin}: the system has no components")
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise SspError(f"{origin}: component names must be unique; repeated: {duplicates}")
    variables, declared = {}, {}
    for c in scenario.components:
        where = f"{_place(origin, c.line)}: component {c.name!r}"
        variables[c.name] = fmu = _fmu_variables(c, where)
        declared[c.name] = {k.name: k for k in c.connectors}
        for k in c.connectors:
            v = fmu.get(k.name)
            if v is None:
                raise SspError(f"{where}: connector {k.name!r} is not a variable of {c.source.name}; "
                               f"valid names: {_sample(fmu)}")
            if k.kind in KIND_CAUSALITY and v.causality not in KIND_CAUSALITY[k.kind]:
                raise SspError(f"{where}: connector {k.name!r} has kind {k.kind!r} but the FMU variable's "
                               f"causality is {v.causality!r}")
            if k.type != v.type:
                raise SspError(f"{where}: connector {k.name!r} is declared {k.type} but the FMU variable is {v.type}")
        for key, value in c.parameters.items():
            v = fmu.get(key)
            if v is None:
                raise SspError(f"{where}: parameter {key!r} is not a variable of {c.source.name}; "
                               f"valid parameters: {_sample({n: x for n, x in fmu.items() if x.causality == 'parameter'})}")
            if v.causality not in ("parameter", "input") or v.variability == "constant":
                raise SspError(f"{where}: {key!r} has causality {v.causality!r}, variability {v.variability!r}: "
                               f"only parameters and inputs' start values can be set")
            expected = SSP_TYPES[v.type]
            if type(value) is not expected:
                raise SspError(f"{where}: parameter {key!r} = {value!r} is of type {format_value(value)[0]} but the "
                               f"FMU variable is {v.type}")
        if c.step is not None and c.step <= 0:
            raise SspError(f"{where}: StepSizeHint {float(c.step):g} must be positive")
    _check_record_patterns(scenario, variables)
    bound_inputs: dict[tuple[str, str], Connection] = {}
    for link in scenario.connections:
        for element, connector, kind in ((link.start_element, link.start_connector, "output"),
                                         (link.end_element, link.end_connector, "input")):
            where = f"{_place(origin, link.line)}: connection {link}"
            if element not in variables:
                raise SspError(f"{where}: no component {element!r}; components: {names}")
            if connector not in declared[element]:
                raise SspError(f"{where}: {element!r} declares no connector {connector!r}; add "
                               f'<ssd:Connector name="{connector}" kind="{kind}"> to it')
            causality = variables[element][connector].causality
            if causality != kind:
                raise SspError(f"{where}: {element}.{connector} has causality {causality!r}; a connection "
                               f"goes from an output to an input")
        source_type = variables[link.start_element][link.start_connector].type
        target_type = variables[link.end_element][link.end_connector].type
        if source_type != target_type:
            raise SspError(f"{_place(origin, link.line)}: connection {link}: types differ ({source_type} to {target_type})")
        key = (link.end_element, link.end_connector)
        if key in bound_inputs:
            raise SspError(f"{_place(origin, link.line)}: input {key[0]}.{key[1]} is driven twice: by {bound_inputs[key]} and {link}")
        bound_inputs[key] = link


def _check_record_patterns(scenario: Scenario, variables: dict[str, dict]) -> None:
    """Every ``Record`` pattern chooses at least one output (a pattern that records nothing
    is a misspelling, found before the run rather than after it)."""
    outputs = [f"{c}.{name}" for c, fmu in variables.items() for name, v in fmu.items()
               if v.causality == "output" and v.type in ("Real", "Integer", "Boolean")]
    unmatched = recorded_outputs(scenario.recorded, outputs)[1]
    if unmatched:
        raise SspError(f"{scenario.origin or '<scenario>'}: Record pattern {unmatched[0]!r} matches no output; "
                       f"outputs are named Component.variable, e.g. {_sample({o: None for o in outputs}, 6)}")


def _place(origin, line: int | None) -> str:
    return f"{origin}:{line}" if line else str(origin)


def _sample(variables: dict, n: int = 12) -> str:
    names = sorted(variables)
    return ", ".join(names[:n]) + (f", … ({len(names)} in all)" if len(names) > n else "") if names else "(none)"


def parse_override(scenario: Scenario, text: str) -> tuple[str, str, Value]:
    """``Component.parameter=value`` → (component, parameter, typed value), checked."""
    target, equals, raw = text.partition("=")
    component, dot, parameter = target.partition(".")
    if not (equals and dot and component and parameter):
        raise SspError(f"--set {text!r}: expected Component.parameter=value")
    try:
        c = scenario.component(component)
    except KeyError:
        raise SspError(f"--set {text!r}: no component {component!r}; components: "
                       f"{[x.name for x in scenario.components]}") from None
    variables = _fmu_variables(c, f"--set {text!r}")
    if parameter not in variables:
        raise SspError(f"--set {text!r}: {component} has no variable {parameter!r}; valid parameters: "
                       f"{_sample({n: v for n, v in variables.items() if v.causality == 'parameter'})}")
    kind = variables[parameter].type
    try:
        if kind == "Boolean":
            if raw.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            value: Value = raw.lower() in ("true", "1")
        else:
            value = SSP_TYPES[kind](raw)
    except ValueError:
        raise SspError(f"--set {text!r}: {raw!r} is not a valid {kind} for {component}.{parameter}") from None
    return component, parameter, value


# -- writing ---------------------------------------------------------------------------
def _exact(value: Fraction) -> str:
    """Decimal text of a time; decimal inputs (0.005) read back as the same Fraction."""
    return repr(float(value))


def to_xml(scenario: Scenario, sources: dict[str, str]) -> etree._ElementTree:
    """The ``.ssd`` tree of ``scenario``, with component ``sources`` as given."""
    root = etree.Element(f"{SSD}SystemStructureDescription", nsmap=NSMAP, version="1.0", name=scenario.name)
    system = etree.SubElement(root, f"{SSD}System", name="Root")
    elements = etree.SubElement(system, f"{SSD}Elements")
    for c in scenario.components:
        element = etree.SubElement(elements, f"{SSD}Component", name=c.name, source=sources[c.name],
                                   type="application/x-fmu-sharedlibrary")
        if c.connectors:
            connectors = etree.SubElement(element, f"{SSD}Connectors")
            for k in c.connectors:
                connector = etree.SubElement(connectors, f"{SSD}Connector", name=k.name, kind=k.kind)
                etree.SubElement(connector, f"{SSC}{k.type}")
        if c.parameters:
            binding = etree.SubElement(etree.SubElement(element, f"{SSD}ParameterBindings"),
                                       f"{SSD}ParameterBinding")
            values = etree.SubElement(binding, f"{SSD}ParameterValues")
            parameter_set = etree.SubElement(values, f"{SSV}ParameterSet", version="1.0", name=c.name)
            parameters = etree.SubElement(parameter_set, f"{SSV}Parameters")
            for key, value in c.parameters.items():
                type_name, text = format_value(value)
                parameter = etree.SubElement(parameters, f"{SSV}Parameter", name=key)
                etree.SubElement(parameter, f"{SSV}{type_name}", value=text)
        if c.step is not None:
            annotation = etree.SubElement(etree.SubElement(element, f"{SSD}Annotations"), f"{SSC}Annotation",
                                          type=OSP_TYPE)
            etree.SubElement(annotation, f"{OSP}StepSizeHint", value=_exact(c.step))
    if scenario.connections:
        connections = etree.SubElement(system, f"{SSD}Connections")
        for link in scenario.connections:
            etree.SubElement(connections, f"{SSD}Connection", startElement=link.start_element,
                             startConnector=link.start_connector, endElement=link.end_element,
                             endConnector=link.end_connector)
    experiment = etree.SubElement(root, f"{SSD}DefaultExperiment", startTime=_exact(scenario.start_time))
    if scenario.stop_time is not None:
        experiment.set("stopTime", _exact(scenario.stop_time))
    annotations = etree.SubElement(experiment, f"{SSD}Annotations")
    try:
        base = base_step(scenario)
    except ScheduleError as error:
        raise SspError(f"{scenario.origin or scenario.name}: cannot write the base step libcosim needs: {error}") from None
    osp = etree.SubElement(annotations, f"{SSC}Annotation", type=OSP_TYPE)
    etree.SubElement(etree.SubElement(osp, f"{OSP}Algorithm"), f"{OSP}FixedStepAlgorithm", baseStepSize=_exact(base))
    ours = etree.SubElement(annotations, f"{SSC}Annotation", type=INSFMU_TYPE)
    run = etree.SubElement(ours, f"{INSFMU}Run", seed=str(scenario.seed))
    if scenario.output_interval is not None:
        run.set("outputInterval", _exact(scenario.output_interval))
    if scenario.recorded:
        etree.SubElement(run, f"{INSFMU}Record", variables=" ".join(scenario.recorded))
    return etree.ElementTree(root)


def _run_seed_bound(scenario: Scenario) -> Scenario:
    """``scenario`` with ``seed`` = the run seed bound on every component whose FMU takes
    one (:func:`insfmu.fmi.seeding.takes_run_seed`) and that leaves it free: what our master
    sets, written for any master."""
    components = []
    for c in scenario.components:
        variables = _fmu_variables(c, f"{_place(scenario.origin or '<scenario>', c.line)}: component {c.name!r}")
        if takes_run_seed(variables.get("seed")) and "seed" not in c.parameters:
            c = dataclasses.replace(c, parameters={**c.parameters, "seed": scenario.seed})
        components.append(c)
    return dataclasses.replace(scenario, components=tuple(components))


def save(scenario: Scenario, path: str | Path) -> Path:
    """Write ``scenario`` as a folder (``SystemStructure.ssd``), an ``.ssd`` (FMU sources
    relative to it) or an ``.ssp`` archive (:func:`export`), atomically, with the run seed
    bound on every seeded component (:func:`_run_seed_bound`)."""
    path = Path(path)
    if path.suffix == ".ssp":
        return export(scenario, path)
    scenario = _run_seed_bound(scenario)
    ssd = path / "SystemStructure.ssd" if path.suffix != ".ssd" else path
    ssd.parent.mkdir(parents=True, exist_ok=True)
    base = ssd.parent.resolve()
    sources = {c.name: _relative(c.source, base) for c in scenario.components}
    relative = _files_rewritten(scenario, lambda value: _relative(Path(value), base))
    atomic_write(ssd, lambda stream: stream.write(_text(to_xml(relative, sources))), binary=True)
    return ssd


#: the time stamp of every member of an exported archive (zip's earliest), for the same bytes
ARCHIVE_TIME = (1980, 1, 1, 0, 0, 0)


def export(scenario: Scenario, path: str | Path) -> Path:
    """Pack ``scenario`` into the ``.ssp`` archive ``path``: ``SystemStructure.ssd`` first,
    then its FMUs and file parameters' files under ``resources/`` by name (the ``.ssd``
    refers to them there), every member a regular file of mode 0644 with a fixed time
    stamp, so that the same scenario packs to the same bytes. It runs under ``insfmu
    run`` and libcosim alike."""
    path = Path(path)
    if path.suffix != ".ssp":
        raise SspError(f"{path}: an exported scenario is an .ssp archive; give a file name ending in .ssp")
    scenario = _run_seed_bound(scenario)
    members: dict[str, Path] = {}
    for source in [c.source for c in scenario.components] + [
            Path(v) for c in scenario.components for n, v in c.parameters.items() if is_file_parameter(n, v)]:
        name = f"resources/{source.name}"
        if members.setdefault(name, source.resolve()) != source.resolve():
            raise SspError(f"{path}: two files would be {name} in the archive: {members[name]} and "
                           f"{source.resolve()}; give them different names")
    packed = _files_rewritten(scenario, lambda value: f"resources/{Path(value).name}")
    ssd = _text(to_xml(packed, {c.name: f"resources/{c.source.name}" for c in scenario.components}))

    def write(stream) -> None:
        with zipfile.ZipFile(stream, "w", zipfile.ZIP_DEFLATED) as archive:
            for name, data in [("SystemStructure.ssd", ssd)] + [(n, members[n].read_bytes()) for n in sorted(members)]:
                member = zipfile.ZipInfo(name, ARCHIVE_TIME)
                member.external_attr = 0o100644 << 16  # a regular file, rw-r--r--
                archive.writestr(member, data, zipfile.ZIP_DEFLATED)

    atomic_write(path, write, binary=True)
    return path


def _relative(target: Path, base: Path) -> str:
    return Path(os.path.relpath(target.resolve(), base)).as_posix()


def _text(tree) -> bytes:
    etree.indent(tree, space="  ")
    return etree.tostring(tree, xml_declaration=True, encoding="UTF-8", pretty_print=True)
