"""The Strapdown's default parameter set, with the carrier hand-over state from the truth.

The initial position, velocity and attitude of the navigation are, by default, the
Aldebaran release state (DESIGN §4): the Trajectory block's state at t = 0 with its
default parameters. So that there is one source of truth, ``strapdown.ssv`` is
*generated* from :class:`trajectory_fmu.trajectory.TrajectoryBlock` by this module
(``python -m nav_fmu.handover`` rewrites it), and ``tests/test_strapdown.py`` checks
that the file still matches the truth. Inside the FMU only the ``.ssv`` is read (the
trajectory family is not bundled with the Strapdown).

:func:`release_state` also serves tests and studies that start the navigation on another
motion or at another time: it returns the ``initial_*`` parameters of the truth at ``t``.

Public: :func:`release_state`, :func:`default_values`, :func:`declarations`, :func:`render`,
:func:`write_defaults`, :data:`HANDOVER`, :data:`SETTINGS`.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Mapping
from xml.sax.saxutils import quoteattr

from insfmu import units as fmi
from insfmu.ports import element_names
from insfmu.ssv import format_value

DEFAULTS_FILE = Path(__file__).resolve().parent / "strapdown.ssv"

#: the hand-over state, from the truth: (name, elements, unit, description)
HANDOVER: tuple[tuple[str, int, fmi.Unit, str], ...] = (
    ("initial_r_i", 3, fmi.M, "hand-over position, ECI [m]: the Aldebaran release (truth at t = 0)"),
    ("initial_v_i", 3, fmi.M_S, "hand-over velocity, ECI [m/s]"),
    ("initial_q_bi", 4, fmi.ONE, "hand-over attitude, ECI to body, scalar first [1]"),
)
#: every parameter but the hand-over state: (name, elements or None for a scalar, default,
#: unit of a Real or None, description)
SETTINGS: tuple[tuple[str, int | None, float | int | bool | str, fmi.Unit | None, str], ...] = (
    ("initial_r_error_i", 3, 0.0, fmi.M, "initial position error, ECI [m]"),
    ("initial_v_error_i", 3, 0.0, fmi.M_S, "initial velocity error, ECI [m/s] (source table 11: 0 to 2 m/s)"),
    ("initial_attitude_error_b", 3, 0.0, fmi.RAD, "initial attitude error, rotation vector of the navigation body "
                                                  "frame from the true one, body axes [rad] (source tables 12-13: "
                                                  "0 to 0.1)"),
    ("coning", None, "savage", None, "none | 2-sample | 3-sample | savage (nav_fmu/coning.py)"),
    ("rate_window", None, 10, None, "attitude-rate output omega_ib_b: mean over the last rate_window INS intervals "
                                    "(1: the last Δθ/Δt; quantisation error LSB/(rate_window·Δt), lag "
                                    "rate_window·Δt/2)"),
    ("gravity_order", None, 2, None, "navigation gravity: 2 = J2 (the requirement), 4 = J2..J4 "
                                     "(insfmu.earth.gravity_i)"),
    ("loop_tolerance", None, 1e-09, fmi.M, "position-velocity-gravity loop: stop when the position moves less [m]"),
    ("loop_max_iterations", None, 5, None, "position-velocity-gravity loop: at most this many passes"),
    ("hybridisation", None, "position", None, "free (free-inertial) | position (design 1) | modified (design 2)"),
    ("velocity_update", None, True, None, "design 3: velocity from the position corrections (not in free mode)"),
    ("t_velocity_update", None, 137.0, fmi.S, "t_v [s]: velocity updates from fixes of this epoch on (source 6.5.4)"),
    ("velocity_update_fixes", None, 4, None, "position corrections per velocity update (source 6.5.3)"),
    ("history_duration", None, 4.0, fmi.S, "INS history kept for the fixes' re-propagation [s]; above the GNSS "
                                           "latency"),
)


def declarations() -> dict[str, tuple[fmi.Unit | None, str]]:
    """Every parameter's FMI name (``name[k]`` for a vector's elements) → (unit of a Real
    or None, description), in the order of ``strapdown.ssv``."""
    entries = [(name, size, unit, text) for name, size, unit, text in HANDOVER] + \
        [(name, size, unit, text) for name, size, _, unit, text in SETTINGS]
    return {element: (unit, text) for name, size, unit, text in entries for element in element_names(name, size)}


def release_state(trajectory_parameters: Mapping | None = None, t: float = 0.0) -> dict[str, float]:
    """``initial_r_i[k]``, ``initial_v_i[k]``, ``initial_q_bi[k]`` of the truth at ``t``.

    Parameters
    ----------
    trajectory_parameters : mapping, optional
        Trajectory parameters (default: its defaults, the Aldebaran mission).
    t : float
        Hand-over epoch [s].
    """
    from trajectory_fmu.trajectory import TrajectoryBlock   # development side only

    block = TrajectoryBlock(dict(trajectory_parameters or {}), 1)
    out = block.outputs_at_start(t)
    values: dict[str, float] = {}
    for name, key in (("initial_r_i", "r_i"), ("initial_v_i", "v_i"), ("initial_q_bi", "q_bi")):
        for k, x in enumerate(out[key][0], start=1):
            values[f"{name}[{k}]"] = float(x)
    return values


def default_values() -> dict[str, float | int | bool | str]:
    """The whole default set: the release state then :data:`SETTINGS`."""
    return {**release_state(), **{element: value for name, size, value, _, _ in SETTINGS
                                  for element in element_names(name, size)}}


def render(values: Mapping[str, float | int | bool | str]) -> str:
    """The text of ``strapdown.ssv`` (SSP 1.0 parameter set with comments)."""
    comments = {name: text for name, (_, text) in declarations().items()   # a vector's on its first element
                if not name.endswith("]") or name.endswith("[1]")}
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             "<!-- Default parameters of the Strapdown block (nav_fmu/strapdown.py). GENERATED by",
             "     `python -m nav_fmu.handover` from trajectory_fmu (the initial_* state is the truth at",
             "     release, DESIGN 4); edit SETTINGS in nav_fmu/handover.py, not this file. SI units, radians. -->",
             '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"',
             '                  version="1.0" name="strapdown">',
             "  <ssv:Parameters>"]
    for name, value in values.items():
        kind, text = format_value(value)
        comment = comments.get(name, "")
        line = (f"    <ssv:Parameter name={quoteattr(name)}><ssv:{kind} value={quoteattr(text)}/>"
                f"</ssv:Parameter>")
        lines.append(line + (f"  <!-- {comment} -->" if comment else ""))
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def write_defaults(path: str | os.PathLike = DEFAULTS_FILE) -> None:
    """(Re)write ``strapdown.ssv`` from the truth, atomically."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as stream:
        stream.write(render(default_values()))
    os.replace(tmp, path)


if __name__ == "__main__":
    write_defaults()
    print(f"wrote {DEFAULTS_FILE}")
