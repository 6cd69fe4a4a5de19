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

Public: :data:`NAVIGATION_MODELS`, :func:`release_state`, :func:`default_values`, :func:`declarations`, :func:`domains`, :func:`render`,
:func:`write_defaults`, :data:`HANDOVER`, :data:`SETTINGS`.
"""
from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path
from typing import Mapping
from xml.sax.saxutils import quoteattr

from insfmu.fmi import units as fmi
from insfmu.fmi.domains import Domain, boolean, integer, one_of, positive, real
from insfmu.fmi.ports import element_names
from insfmu.fmi.ssv import format_value
from insfmu.physics.earth import GRAVITY_ORDERS
from nav_fmu.coning import CONING_ORDERS
from nav_fmu.hybridisation import HYBRIDISATION_MODES

DEFAULTS_FILE = Path(__file__).resolve().parent / "strapdown.ssv"
#: the navigation FMUs (model names), whose parameters hold the hand-over state
NAVIGATION_MODELS = ("Strapdown", "StrapdownEkf")

# -- the domains' limits (insfmu.fmi.domains)
#: an ECI position within 100,000 km of the Earth's centre (the geostationary orbit is at 42,164 km)
POSITION = real(-1e8, 1e8, "within 100,000 km of the Earth's centre")
#: a speed bound to the Earth: below the escape speed at its surface
VELOCITY = real(-12000, 12000, "a body bound to the Earth stays below the escape speed, 11.2 km/s")
#: the hand-over comes from the carrier's navigation, good to metres: 100 km or 100 m/s is not
#: an initial error but another trajectory (and leaves the hybridisation's linear model)
POSITION_ERROR = real(-1e5, 1e5, "a hand-over error; 100 km is another trajectory, not an initial error")
VELOCITY_ERROR = real(-100, 100, "a hand-over error (source table 11: 0 to 2 m/s); 100 m/s is another trajectory")
ATTITUDE_ERROR = real(-math.pi, math.pi, "a rotation vector's angle, up to half a turn (source tables 12-13: 0 to "
                                         "0.1 rad)")

#: the hand-over state, from the truth: (name, elements, unit, description, domain)
HANDOVER: tuple[tuple[str, int, fmi.Unit, str, Domain], ...] = (
    ("initial_r_i", 3, fmi.M, "hand-over position, ECI [m]: the Aldebaran release (truth at t = 0)", POSITION),
    ("initial_v_i", 3, fmi.M_S, "hand-over velocity, ECI [m/s]", VELOCITY),
    ("initial_q_bi", 4, fmi.ONE, "hand-over attitude, ECI to body, scalar first [1]",
     real(-1, 1, "an element of a unit quaternion")),
)
#: every parameter but the hand-over state: (name, elements or None for a scalar, default,
#: unit of a Real or None, description, domain)
SETTINGS: tuple[tuple[str, int | None, float | int | bool | str, fmi.Unit | None, str, Domain], ...] = (
    ("initial_r_error_i", 3, 0.0, fmi.M, "initial position error, ECI [m]", POSITION_ERROR),
    ("initial_v_error_i", 3, 0.0, fmi.M_S, "initial velocity error, ECI [m/s] (source table 11: 0 to 2 m/s)",
     VELOCITY_ERROR),
    ("initial_attitude_error_b", 3, 0.0, fmi.RAD, "initial attitude error, rotation vector of the navigation body "
                                                  "frame from the true one, body axes [rad] (source tables 12-13: "
                                                  "0 to 0.1)", ATTITUDE_ERROR),
    ("coning", None, "savage", None, "none | 2-sample | 3-sample | savage (nav_fmu/coning.py)",
     one_of(*CONING_ORDERS)),
    ("rate_window", None, 10, None, "attitude-rate output omega_ib_b: mean over the last rate_window INS intervals "
                                    "(1: the last Δθ/Δt; quantisation error LSB/(rate_window·Δt), lag "
                                    "rate_window·Δt/2)",
     integer(1, 100000, "INS intervals held per run")),
    ("rate_extrapolation", None, False, None, "attitude-rate output carried from the window's midpoint to its end, "
                                              "for a vehicle spinning about x whose turns are inertial: linearly "
                                              "about x, the transverse part turned by the spin (nav_fmu/strapdown.py)",
     boolean()),
    ("gravity_order", None, 2, None, "navigation gravity: 2 = J2 (the requirement), 4 = J2..J4 "
                                     "(insfmu.physics.earth.gravity_i)", one_of(*GRAVITY_ORDERS)),
    ("loop_tolerance", None, 1e-09, fmi.M, "position-velocity-gravity loop: stop when the position moves less [m]",
     positive()),
    ("loop_max_iterations", None, 5, None, "position-velocity-gravity loop: at most this many passes",
     integer(1, 1000, "passes per INS interval")),
    ("hybridisation", None, "position", None, "free (free-inertial) | position (design 1) | modified (design 2)",
     one_of(*HYBRIDISATION_MODES)),
    ("velocity_update", None, True, None, "design 3: velocity from the position corrections (not in free mode)",
     boolean()),
    ("t_velocity_update", None, 137.0, fmi.S, "t_v [s]: velocity updates from fixes of this epoch on (source 6.5.4)",
     real(why="a time past the stop time is allowed: no velocity update")),
    ("velocity_update_fixes", None, 4, None, "position corrections per velocity update (source 6.5.3)",
     integer(1, None)),
    ("history_duration", None, 4.0, fmi.S, "INS history kept for the fixes' re-propagation [s]; above the GNSS "
                                           "latency", positive()),
)


def declarations() -> dict[str, tuple[fmi.Unit | None, str]]:
    """Every parameter's FMI name (``name[k]`` for a vector's elements) → (unit of a Real
    or None, description), in the order of ``strapdown.ssv``."""
    entries = [(name, size, unit, text) for name, size, unit, text, _ in HANDOVER] + \
        [(name, size, unit, text) for name, size, _, unit, text, _ in SETTINGS]
    return {element: (unit, text) for name, size, unit, text in entries for element in element_names(name, size)}


def domains() -> dict[str, Domain]:
    """Every parameter's FMI name → its domain (:mod:`insfmu.fmi.domains`)."""
    entries = [(name, size, domain) for name, size, *_, domain in (*HANDOVER, *SETTINGS)]
    return {element: domain for name, size, domain in entries for element in element_names(name, size)}


def release_state(trajectory_parameters: Mapping | None = None, t: float = 0.0) -> dict[str, float]:
    """``initial_r_i[k]``, ``initial_v_i[k]``, ``initial_q_bi[k]`` of the truth at ``t``.

    Parameters
    ----------
    trajectory_parameters : mapping, optional
        Trajectory parameters (default: its defaults, the Aldebaran mission).
    t : float
        Hand-over epoch [s].
    """
    from trajectory_fmu.trajectory import TrajectoryBlock  # development side only

    block = TrajectoryBlock(dict(trajectory_parameters or {}), 1)
    out = block.outputs_at_start(t)
    values: dict[str, float] = {}
    for name, key in (("initial_r_i", "r_i"), ("initial_v_i", "v_i"), ("initial_q_bi", "q_bi")):
        for k, x in enumerate(out[key][0], start=1):
            values[f"{name}[{k}]"] = float(x)
    return values


def default_values() -> dict[str, float | int | bool | str]:
    """The whole default set: the release state then :data:`SETTINGS`."""
    return {**release_state(), **{element: value for name, size, value, *_ in SETTINGS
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
