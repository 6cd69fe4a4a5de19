"""A scenario written anywhere that runs there: ``insfmu scenario new`` (issue 19).

From a base scenario (the default: ``scenarios/aldebaran``), its overrides applied, the
folder ``DEST`` is written so that it runs wherever it is and wherever it is copied:

* its FMUs copied into ``DEST/fmus/`` (a scenario may only run FMUs of its own folder or
  of a ``fmus/`` folder above it: :func:`insfmu.cosim.ssp.source_roots`);
* its parameter files (replay data) copied beside its ``SystemStructure.ssd``;
* each Strapdown's hand-over state (``initial_r_i``, ``initial_v_i``, ``initial_q_bi``)
  bound to the truth's at the start time (:func:`nav_fmu.handover.release_state` of the
  scenario's Trajectory), unless ``keep`` names it: the navigation then starts on the
  truth plus the initial errors the scenario states (``initial_*_error*``), whatever
  motion it flies. The state is written by this tool, not taken by the FMU from its
  inputs at initialisation, so that the Strapdown needs no truth connection and runs
  the same under any master (which need not propagate inputs before initialisation).

Public: :func:`new_scenario`, :func:`handed_over`, :func:`truth_component`.
"""
from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

from insfmu.cosim import ssp
from insfmu.cosim.scenario import Component, Scenario
from nav_fmu.handover import NAVIGATION_MODELS, release_state


def truth_component(scenario: Scenario) -> Component | None:
    """The scenario's one Trajectory component (by its FMU's model), else None."""
    truths = [c for c in scenario.components if _model(c) == "Trajectory"]
    return truths[0] if len(truths) == 1 else None


def _model(component: Component) -> str | None:
    try:
        return ssp.model_description(component.source).modelName
    except Exception:
        return None


def handed_over(scenario: Scenario, keep: set[str] = frozenset()) -> Scenario:
    """``scenario`` with each Strapdown's hand-over state bound to the truth's at the start
    time, but for the parameters named in ``keep`` (``Component.parameter[k]``)."""
    truth = truth_component(scenario)
    if truth is None:
        return scenario
    state = release_state(truth.parameters, float(scenario.start_time))
    overrides = {}
    for c in scenario.components:
        if _model(c) in NAVIGATION_MODELS:
            overrides[c.name] = {name: value for name, value in state.items() if f"{c.name}.{name}" not in keep}
    return scenario.with_parameters(overrides)


def new_scenario(scenario: Scenario, dest: str | Path, keep: set[str] = frozenset()) -> Path:
    """Write ``scenario`` as the folder ``dest`` (which must not exist, or be empty) with
    its FMUs and parameter files copied in and the hand-over state derived
    (:func:`handed_over`); returns the ``.ssd`` written. Nothing is left behind when a
    copy fails."""
    dest = Path(dest)
    if dest.exists() and (not dest.is_dir() or any(dest.iterdir())):
        raise ssp.SspError(f"{dest}: exists and is not an empty folder; give a new folder (nothing was written)")
    scenario = handed_over(scenario, keep)
    created = not dest.exists()
    try:
        (dest / "fmus").mkdir(parents=True, exist_ok=True)
        copied: dict[str, Path] = {}
        components = []
        for c in scenario.components:
            target = dest / "fmus" / c.source.name
            if copied.setdefault(c.source.name, c.source.resolve()) != c.source.resolve():
                raise ssp.SspError(f"components share the FMU file name {c.source.name} but not the file "
                                   f"({copied[c.source.name]}, {c.source}); rename one")
            if not target.exists():
                shutil.copy2(c.source, target)
            parameters = dict(c.parameters)
            for name, value in c.parameters.items():
                if ssp.is_file_parameter(name, value):
                    data = Path(value)
                    if not data.is_file():
                        raise ssp.SspError(f"component {c.name!r}: parameter {name} = {value!r} is not a file")
                    shutil.copy2(data, dest / data.name)
                    parameters[name] = str((dest / data.name).resolve())
            components.append(dataclasses.replace(c, source=target.resolve(), source_text="", parameters=parameters))
        written = ssp.save(dataclasses.replace(scenario, name=dest.resolve().name, components=tuple(components)), dest)
    except BaseException:
        _remove(dest, created)
        raise
    return written


def _remove(dest: Path, created: bool) -> None:
    """Undo a partly written ``dest``: the folder if this call created it, else its contents."""
    if created:
        shutil.rmtree(dest, ignore_errors=True)
        return
    for path in dest.iterdir():
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()

