"""Campaign files: a base scenario, one-at-a-time sweeps, grids and Monte Carlo draws (TOML).

A campaign file names what a sensitivity study runs; :mod:`insfmu.study.campaign_cluster` runs
it on dask. Every key is checked when the file is read (an error names the file, the
table and the key, the value and what is valid), before anything runs::

    [campaign]
    scenario = "../aldebaran"      # folder, .ssd or .ssp, relative to this file
    stop_time = 150.0              # the window [s] (default: the scenario's stop time)
    draws = 2                      # Monte Carlo draws per case: run seeds seed, seed + 1, ...
    seed = 20140601                # default: the scenario's run seed
    segments = ["whole run"]       # segments of the figures kept (default: all)
    base = true                    # run the base scenario as a case too (default: true)

    [set]                          # overrides of every case, Component.parameter = value
    "Strapdown.hybridisation" = "free"

    [[sweep]]                      # one at a time: the base with this parameter changed
    parameter = ["ImuSensor.gyro_arw_deg_rt_h", "SensorCorrection.gyro_arw_deg_rt_h"]
    values = [0.0, 0.1, 1.0]       # each value given to every parameter listed
    label = "gyro ARW"             # the cases' name before "=value" (default: the first parameter)
    set = { "Strapdown.hybridisation" = "free" }   # overrides of this sweep's cases only

    [[sweep]]                      # the INS rate f [Hz]: the sensor's and the correction's
    parameter = "ins_rate_hz"      # sample_rate_hz, every step but the Gnss's and the base
    values = [100.0, 400.0]        # step 1/f (:data:`INS_RATE`)

    [[grid]]                       # every combination of the values
    "ImuSensor.accel_bias_ug" = [50.0, 350.0]
    "Gnss.fix_interval" = [1.0, 2.0]

    [[budget]]                     # the largest value meeting every requirement in every draw
    parameter = ["ImuSensor.gyro_arw_deg_rt_h", "SensorCorrection.gyro_arw_deg_rt_h"]
    low = 0.0                      # a value that passes, and one that fails
    high = 10.0
    steps = 6                      # bisections: the budget to (high − low) / 2^steps (default 6)
    scale = "log"                  # halve the interval's ratio, not its length (low > 0; default linear)
    requirements = ["attitude roll", "attitude pitch", "attitude yaw"]   # judged (default: all)

A case is the base scenario with its overrides; its *definition* (the scenario's
content, the project's code, the overrides, the window, the draws and the seed) is what
a rerun compares to decide whether a stored result still holds (:func:`definition`).

Public: :func:`load`, :class:`CampaignFile`, :class:`Case`, :class:`Budget`, :func:`definition`,
:func:`with_ins_rate`, :data:`INS_RATE`,
:func:`code_digest`, :class:`CampaignFileError`.
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import re
import tomllib
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from insfmu.cosim import preflight, ssp
from insfmu.cosim.scenario import Scenario

TABLES = {"campaign", "set", "sweep", "grid", "budget"}
SWEEP_KEYS = {"parameter", "values", "label", "set"}
#: the pseudo-parameter of the INS rate [Hz]: ImuSensor and SensorCorrection ``sample_rate_hz``,
#: the step of every component but the Gnss (its own) and the base step 1/f
INS_RATE = "ins_rate_hz"
INS_COMPONENTS = ("ImuSensor", "SensorCorrection")
BUDGET_KEYS = {"parameter", "low", "high", "steps", "requirements", "scale"}
CAMPAIGN_KEYS = {"scenario": str, "stop_time": (int, float), "draws": int, "seed": int, "segments": list,
                 "base": bool}
#: the packages whose code a case's result depends on (the batch engine runs it directly)
CODE_PACKAGES = ("insfmu", "trajectory_fmu", "imu_fmu", "nav_fmu", "gnss_fmu")


class CampaignFileError(ssp.SspError):
    """A campaign file that cannot be run: the message names the file and the key."""


@dataclass(frozen=True)
class Case:
    """One case: its name and its overrides ((component, parameter, value), in order)."""

    name: str
    overrides: tuple[tuple[str, str, object], ...]   #: (component, parameter, value); ("", INS_RATE, f)
    family: str = ""              #: the sweep's label ("" for the base and grids)
    value: object = None          #: the value the sweep gave

    def scenario(self, base: Scenario) -> Scenario:
        """``base`` with this case's overrides."""
        merged: dict[str, dict] = {}
        rate = None
        for component, parameter, value in self.overrides:
            if component == "":
                rate = value
            else:
                merged.setdefault(component, {})[parameter] = value
        scenario = base.with_parameters(merged)
        return scenario if rate is None else with_ins_rate(scenario, rate)

    @property
    def slug(self) -> str:
        """The name as a file name: letters, digits, ``.``, ``_``, ``=`` and ``-`` kept."""
        return re.sub(r"[^A-Za-z0-9._=-]+", "_", self.name)[:80]


@dataclass(frozen=True)
class Budget:
    """A bisection for the largest value of ``parameters`` (each given the value) that meets
    every requirement in every draw, between ``low`` and ``high`` in ``steps`` halvings."""

    parameters: tuple[str, ...]
    low: float
    high: float
    steps: int
    requirements: tuple[str, ...] | None = None   #: the DESIGN §7 rows judged (None: every one)
    scale: str = "linear"         #: "log": the middle of a step is the geometric mean

    def middle(self, low: float, high: float) -> float:
        """The value halfway between ``low`` and ``high`` on the budget's scale."""
        return (low * high) ** 0.5 if self.scale == "log" else 0.5 * (low + high)

    def case(self, base: Scenario, value: float, path: Path, where: str) -> Case:
        """The case of ``value``."""
        return Case(f"budget {self.parameters[0]}={value!r}",
                    tuple(_override(path, where, base, name, value) for name in self.parameters))


@dataclass(frozen=True)
class CampaignFile:
    path: Path
    name: str
    scenario: Scenario            #: the base, its window and the [set] overrides applied
    draws: int
    seed: int
    segments: tuple[str, ...] | None
    cases: tuple[Case, ...]
    swept: tuple[str, ...]        #: "Component.parameter" of every sweep and grid, in order
    budgets: tuple[Budget, ...] = ()


def _fail(path: Path, where: str, message: str):
    raise CampaignFileError(f"{path}: {where}: {message}")


def _typed(path: Path, where: str, value, kind, what: str):
    if isinstance(value, bool) and kind is not bool:
        _fail(path, where, f"{value!r} is a Boolean; give {what}")
    if not isinstance(value, kind):
        _fail(path, where, f"{value!r} is not {what}")
    return value


def with_ins_rate(scenario: Scenario, rate_hz: float) -> Scenario:
    """``scenario`` at the INS rate ``rate_hz``: the :data:`INS_COMPONENTS`' ``sample_rate_hz``,
    every component's step but the Gnss's, and the base step, 1/f."""
    step = Fraction(str(rate_hz)) ** -1
    scenario = scenario.with_parameters({name: {"sample_rate_hz": float(rate_hz)} for name in INS_COMPONENTS})
    return dataclasses.replace(scenario, base_step=step, components=tuple(
        c if c.name == "Gnss" else dataclasses.replace(c, step=step) for c in scenario.components))


def _ins_rate(path: Path, where: str, base: Scenario, value) -> tuple[str, str, object]:
    """("", INS_RATE, f) of ``ins_rate_hz = f``: f > 0, and the scenario's other steps (the
    Gnss's, the output interval) whole multiples of 1/f."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        _fail(path, where, f"{INS_RATE} = {value!r}: give a rate in Hz above 0")
    step = Fraction(str(value)) ** -1
    others = [(f"{c.name}'s step", c.step) for c in base.components if c.name == "Gnss" and c.step is not None]
    others += [("output interval", base.output_interval)] if base.output_interval is not None else []
    for what, other in others:
        if other % step:
            _fail(path, where, f"{INS_RATE} = {value!r}: the {what} {float(other):g} s is not a whole multiple "
                               f"of 1/{value:g} s; give a rate f with f × {float(other):g} s an integer")
    return "", INS_RATE, float(value)


def _override(path: Path, where: str, base: Scenario, name: str, value) -> tuple[str, str, object]:
    """(component, parameter, typed value) of ``name = value``, checked against the FMU."""
    if name == INS_RATE:
        return _ins_rate(path, where, base, value)
    if not isinstance(value, (bool, int, float, str)):
        _fail(path, where, f"{name} = {value!r}: give a number, a string or a Boolean")
    text = ("true" if value else "false") if isinstance(value, bool) else str(value)
    try:
        component, parameter, typed = ssp.parse_override(base, f"{name}={text}")
        preflight.check_override(base, component, parameter, typed, f"{name}={text}")
    except ssp.SspError as error:
        _fail(path, where, str(error).replace("--set ", "", 1))
    return component, parameter, typed


def _parameters(path: Path, where: str, value) -> list[str]:
    names = [value] if isinstance(value, str) else value
    if not (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
        _fail(path, where, f"{value!r}: give \"Component.parameter\" or a list of them")
    return names


def load(path: str | Path, stop_time: float | None = None) -> CampaignFile:
    """Read and check the campaign file at ``path`` (module docstring); ``stop_time`` [s], if
    given, cuts every case's window there (a short trial of a file)."""
    path = Path(path)
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CampaignFileError(f"{path}: no such campaign file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise CampaignFileError(f"{path}: not a TOML file: {error}") from None
    unknown = sorted(set(document) - TABLES)
    if unknown:
        _fail(path, f"[{unknown[0]}]", f"unknown table; valid tables are {sorted(TABLES)}")
    settings = document.get("campaign")
    if not isinstance(settings, dict) or "scenario" not in settings:
        _fail(path, "[campaign]", "missing, or without its key scenario = \"FOLDER\" (the base scenario)")
    for key, value in settings.items():
        if key not in CAMPAIGN_KEYS:
            _fail(path, f"[campaign] {key}", f"unknown key; valid keys are {sorted(CAMPAIGN_KEYS)}")
        _typed(path, f"[campaign] {key}", value, CAMPAIGN_KEYS[key], f"a {CAMPAIGN_KEYS[key]}")
    base = ssp.load((path.parent / settings["scenario"]).resolve())
    preflight.check_bound(base)
    if "stop_time" in settings:
        stop = Fraction(str(settings["stop_time"]))
        if stop <= base.start_time:
            _fail(path, "[campaign] stop_time", f"{settings['stop_time']!r} s is not after the scenario's start "
                                                f"time {float(base.start_time):g} s")
        base = dataclasses.replace(base, stop_time=stop)
    if stop_time is not None:
        stop = Fraction(str(stop_time))
        if not base.start_time < stop:
            raise CampaignFileError(f"{path}: --stop-time {stop_time!r} s is not after the scenario's start time "
                                    f"{float(base.start_time):g} s")
        base = dataclasses.replace(base, stop_time=min(stop, base.stop_time))
    draws = settings.get("draws", 1)
    if draws < 1:
        _fail(path, "[campaign] draws", f"{draws!r}: give at least 1")
    segments = settings.get("segments")
    if segments is not None and not all(isinstance(s, str) for s in segments):
        _fail(path, "[campaign] segments", f"{segments!r}: give a list of segment names")
    fixed = [_override(path, f"[set] {name}", base, name, value) for name, value in document.get("set", {}).items()]
    base = Case("base", tuple(fixed)).scenario(base)

    cases, swept = [], []
    if settings.get("base", True):
        cases.append(Case("base", ()))
    for k, sweep in enumerate(document.get("sweep", []), 1):
        where = f"[[sweep]] {k}"
        if not {"parameter", "values"} <= set(sweep) <= SWEEP_KEYS:
            _fail(path, where, f"keys {sorted(sweep)}: give parameter and values, optionally label and set")
        names = _parameters(path, f"{where} parameter", sweep["parameter"])
        values = sweep["values"]
        if not (isinstance(values, list) and values):
            _fail(path, f"{where} values", f"{values!r}: give a non-empty list")
        label = _typed(path, f"{where} label", sweep.get("label", names[0]), str, "a string")
        fixed_here = sweep.get("set", {})
        if not isinstance(fixed_here, dict):
            _fail(path, f"{where} set", f"{fixed_here!r}: give a table of \"Component.parameter\" = value")
        own = tuple(_override(path, f"{where} set {n}", base, n, v) for n, v in fixed_here.items())
        swept += [n for n in names if n not in swept]
        for j, value in enumerate(values):
            overrides = own + tuple(_override(path, f"{where} values[{j}]", base, n, value) for n in names)
            cases.append(Case(f"{label}={value}", overrides, label, value))
    for k, grid in enumerate(document.get("grid", []), 1):
        where = f"[[grid]] {k}"
        if not grid or not all(isinstance(v, list) and v for v in grid.values()):
            _fail(path, where, "give one or more \"Component.parameter\" = [values]")
        swept += [n for n in grid if n not in swept]
        for combination in itertools.product(*grid.values()):
            overrides = tuple(_override(path, f"{where} {n}", base, n, v) for n, v in zip(grid, combination))
            cases.append(Case(";".join(f"{n}={v}" for n, v in zip(grid, combination)), overrides))
    names = [c.name for c in cases]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        _fail(path, "cases", f"{repeated[0]!r} is listed twice; each case once")
    budgets = tuple(_budget(path, f"[[budget]] {k}", base, entry)
                    for k, entry in enumerate(document.get("budget", []), 1))
    if not cases and not budgets:
        _fail(path, "[campaign] base", "false, and no [[sweep]], [[grid]] or [[budget]]: nothing to run")
    return CampaignFile(path, path.stem, base, draws, settings.get("seed", base.seed),
                        None if segments is None else tuple(segments), tuple(cases), tuple(swept), budgets)


def _budget(path: Path, where: str, base: Scenario, entry: dict) -> Budget:
    """A checked [[budget]] entry: its parameters exist and take both ends."""
    unknown = sorted(set(entry) - BUDGET_KEYS)
    if unknown or not {"parameter", "low", "high"} <= set(entry):
        _fail(path, where, f"keys {sorted(entry)}: give parameter, low, high and optionally steps")
    names = _parameters(path, f"{where} parameter", entry["parameter"])
    low = _typed(path, f"{where} low", entry["low"], (int, float), "a number")
    high = _typed(path, f"{where} high", entry["high"], (int, float), "a number")
    steps = _typed(path, f"{where} steps", entry.get("steps", 6), int, "an integer")
    if not low < high:
        _fail(path, where, f"low = {low!r} is not below high = {high!r}")
    if not 1 <= steps <= 30:
        _fail(path, f"{where} steps", f"{steps!r}: give 1 to 30 halvings")
    judged = entry.get("requirements")
    if judged is not None:
        from insfmu.study.analysis import REQUIREMENTS
        valid = [name for name, _, _ in REQUIREMENTS]
        if not (isinstance(judged, list) and judged and all(j in valid for j in judged)):
            _fail(path, f"{where} requirements", f"{judged!r}: give a list of DESIGN §7 rows among {valid}")
    scale = entry.get("scale", "linear")
    if scale not in ("linear", "log") or (scale == "log" and not low > 0):
        _fail(path, f"{where} scale", f"{scale!r} with low = {low!r}: give \"linear\", or \"log\" with low > 0")
    budget = Budget(tuple(names), float(low), float(high), steps, None if judged is None else tuple(judged), scale)
    for value in (budget.low, budget.high):
        budget.case(base, value, path, where)   # both ends in the parameters' domains
    return budget


def code_digest(root: Path | None = None) -> str:
    """SHA-256 of the project's code and data files (``*.py``, ``*.ssv``) that the batch
    engine runs: a case computed by other code is not the same case."""
    root = Path(__file__).resolve().parents[2] if root is None else root
    digest = hashlib.sha256()
    for package in CODE_PACKAGES:
        for file in sorted((root / package).rglob("*")):
            if file.suffix in (".py", ".ssv") and "__pycache__" not in file.parts:
                digest.update(str(file.relative_to(root)).encode())
                digest.update(file.read_bytes())
    return digest.hexdigest()


def definition(campaign: CampaignFile, case: Case, code: str) -> dict:
    """What a case's result depends on, as JSON-ready data (its hash names the stored result)."""
    scenario = case.scenario(campaign.scenario)
    described = {"components": [[c.name, str(c.source), sorted((k, repr(v)) for k, v in c.parameters.items()),
                                 None if c.step is None else str(c.step)] for c in scenario.components],
                 "connections": [str(c) for c in scenario.connections],
                 "start_time": str(scenario.start_time), "stop_time": str(scenario.stop_time),
                 "base_step": None if scenario.base_step is None else str(scenario.base_step),
                 "output_interval": None if scenario.output_interval is None else str(scenario.output_interval)}
    data = {"case": case.name, "scenario": described, "draws": campaign.draws, "seed": campaign.seed,
            "segments": campaign.segments, "code": code}
    return json.loads(json.dumps(data))   # as a stored definition reads back (lists, not tuples)


def definition_key(definition_: dict) -> str:
    """The first 16 hex digits of the SHA-256 of a definition's canonical JSON."""
    return hashlib.sha256(json.dumps(definition_, sort_keys=True).encode()).hexdigest()[:16]
