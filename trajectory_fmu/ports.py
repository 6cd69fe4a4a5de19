"""The Trajectory block's interface (:class:`insfmu.fmi.ports.Ports`): every parameter of
``aldebaran.ssv`` with that file's value as its start value (:data:`PARAMETERS`: unit,
description and domain of each, the domains' limits named above it), no inputs, the outputs of
:class:`trajectory_fmu.trajectory.TrajectoryBlock` and the epoch ``t`` of the outputs,
which downstream blocks tag their samples with. The block writes its outputs straight
into the ports' flat output array (one row copy per step, no copy per output). Any
sequence of step sizes works: a step of another length integrates the steps ahead again
from where the block is."""
from __future__ import annotations

import math

import numpy as np

from insfmu.fmi.domains import Domain, boolean, integer, non_negative, one_of, positive, real, text
from insfmu.fmi.ports import Port, PortArrays, Ports
from insfmu.fmi.ticks import Ticks
from insfmu.fmi.units import M_S, M_S2, ONE, RAD, RAD_S, RAD_S2, M, S, Unit
from insfmu.physics.earth import GRAVITY_ORDERS
from trajectory_fmu.aldebaran import ATTITUDE_LAWS
from trajectory_fmu.replay import ANGLE_UNITS, FORMATS
from trajectory_fmu.trajectory import MOTIONS, OUTPUTS, TrajectoryBlock, default_parameters, trajectory_tick

OUTPUT_PORTS = {
    "r_i": ("position, ECI [m]", M), "v_i": ("velocity, ECI [m/s]", M_S), "a_i": ("acceleration, ECI [m/s2]", M_S2),
    "q_bi": ("attitude quaternion ECI to body, scalar first [1]", ONE),
    "omega_ib_b": ("body angular rate [rad/s]", RAD_S), "domega_ib_b": ("body angular acceleration [rad/s2]", RAD_S2),
    "f_b": ("specific force C_bi (a_i - g), body [m/s2]", M_S2),
    "theta_b": ("running integral of omega_ib_b [rad]", RAD), "nu_b": ("running integral of f_b [m/s]", M_S),
    "dv_i": ("velocity change over the last step, ECI [m/s]", M_S),
    "phi_b": ("the body's turn over the last step, a rotation vector in body axes [rad]", RAD),
}
#: the power laws' coefficients rdot = rdot0 + a tau^x + b tau^y: their unit depends on x, y
_POWER_A, _POWER_B = Unit("m/s^(1+x)", None), Unit("m/s^(1+y)", None)


def _stage(k: int) -> dict[str, tuple[Unit | None, str, Domain]]:
    law = f"stage-{k} radial speed rdot = rdot0 + a tau^x + b tau^y (tau from ignition)"
    return {f"stage{k}_x": (ONE, f"{law}: exponent x [1]", EXPONENT),
            f"stage{k}_y": (ONE, f"{law}: exponent y [1]", EXPONENT),
            f"stage{k}_fit": (None, f"{law}: true: a, b fitted to stage{k}_altitude_end and stage{k}_rdot_end; "
                                    f"false: stage{k}_a, stage{k}_b as given", boolean()),
            f"stage{k}_a": (_POWER_A, f"{law}: a, the source's value (used when stage{k}_fit is false) "
                                      f"[m/s^(1+x)], x = stage{k}_x", real(why="its unit depends on x")),
            f"stage{k}_b": (_POWER_B, f"{law}: b, the source's value (used when stage{k}_fit is false) "
                                      f"[m/s^(1+y)], y = stage{k}_y", real(why="its unit depends on y")),
            f"stage{k}_altitude_end": (M, f"stage-{k} altitude at cut-off, above earth_radius_profile [m]",
                                       FLIGHT_ALTITUDE),
            f"stage{k}_rdot_end": (M_S, f"stage-{k} radial speed at cut-off [m/s]", real(-ESCAPE, ESCAPE, SPEED_WHY))}


# -- the domains' physical limits (insfmu.fmi.domains): a value beyond them is a mistake (a unit,
# a sign, a typing slip), not a mission
#: the speed of a body bound to the Earth stays below the escape speed at its surface, 11.2 km/s
ESCAPE, SPEED_WHY = 12000.0, "a body bound to the Earth stays below the escape speed, 11.2 km/s at the surface"
#: an altitude of the mission: above -1 km (the lowest land is 430 m below sea level) and below
#: 1000 km (the launcher's orbit is at 250 km; above 1000 km the profile is not a launch)
ALTITUDE = real(-1e3, 1e6, "above -1 km (the lowest land is 430 m below sea level), below 1000 km (a launch "
                            "profile ends in low orbit)")
#: the end of a powered phase: the same, up to the geostationary altitude
FLIGHT_ALTITUDE = real(-1e3, 4e7, "above -1 km, below 40,000 km (the geostationary altitude is 35,786 km)")
#: a body rate: 1000 rad/s (160 turns a second) is beyond any launcher or test table, and the
#: truth's running integrals sample it at the step
RATE = real(-1e3, 1e3, "160 turns a second: beyond any launcher's or test table's rate")
#: an angle given in radians: one turn either way (a value in degrees is refused)
ANGLE = real(-2 * math.pi, 2 * math.pi, "one turn either way, in radians")
#: a phase time of the profile, from the release (t = 0); their order is the block's check
PHASE_TIME = non_negative(why="from the release at t = 0; the phases' order is checked when the block is built")
#: an exponent of the powered phases' power laws
EXPONENT = real(0, 20, "tau^x from ignition: x > 0 keeps the law finite at tau = 0; x <= 20 keeps a, b within "
                       "double precision over a mission (1e4^20 = 1e80)", low_open=True)
#: an angular frequency of the laboratory motions [rad/s]: 2 pi times up to 1 kHz, above the
#: fastest sample rate of the validation set (400 Hz)
FREQUENCY = non_negative(2 * math.pi * 1e3, "2 pi times 1 kHz: above the fastest ISA sample rate (400 Hz)")

#: parameter name → (unit of a Real, or None; description; domain), in the order of aldebaran.ssv
PARAMETERS: dict[str, tuple[Unit | None, str, Domain]] = {
    "motion": (None, "truth motion: aldebaran | stationary | rotation | coning | sculling | circular_orbit | replay",
               one_of(*MOTIONS)),
    "gravity_order": (None, "truth gravity in f_b: 0 point mass, 2, 3, 4 (zonal J2..Jn, insfmu.physics.earth)",
                      one_of(*GRAVITY_ORDERS, why="the zonal terms insfmu.physics.earth has")),
    "quadrature_nodes": (None, "Gauss-Legendre points per piece of the running integrals where the integrand "
                               "is not smooth (knots, ignitions)",
                         integer(1, 64, "beyond 64 points a rule gains nothing in double precision")),
    "quadrature_lobatto_nodes": (None, "Gauss-Lobatto points per piece of the regular steps; "
                                       "0: Gauss-Legendre on every step",
                                 integer(0, 64, "0, or 2 and more points (a rule of 1 point is refused when the "
                                                "block is built)")),
    "quadrature_max_interval": (S, "longest quadrature piece of the running integrals, whatever the step [s]",
                                positive()),
    "earth_radius_profile": (M, "Aldebaran: Earth radius of the profile's altitudes [m]",
                             real(6.35e6, 6.39e6, "the Earth's radius: 6356.8 km at the poles to 6378.1 km at "
                                                  "the equator")),
    "release_altitude": (M, "Aldebaran: altitude at release [m]", ALTITUDE),
    "release_speed": (M_S, "Aldebaran: speed at release [m/s]",
                      positive(ESCAPE, "a release has a speed, the profile's direction; " + SPEED_WHY)),
    "release_flight_path_angle": (RAD, "Aldebaran: flight-path angle at release [rad]",
                                  real(-math.pi / 2, math.pi / 2, "from straight down to straight up")),
    "free_fall_gravity": (M_S2, "Aldebaran: constant g of the free-fall law rdot = rdot0 - g tau [m/s2]",
                          positive(10.0, "the Earth's gravity is 9.78 to 9.83 m/s2 at the surface and less "
                                         "above it")),
    "t_stage1_start": (S, "Aldebaran: end of the free fall, stage-1 ignition [s]", PHASE_TIME),
    "t_stage1_end": (S, "Aldebaran: stage-1 cut-off and separation, stage-2 ignition [s]", PHASE_TIME),
    "t_stage2_end": (S, "Aldebaran: stage-2 cut-off, start of the coast [s]", PHASE_TIME),
    "t_stage3_start": (S, "Aldebaran: stage-2 jettison, stage-3 ignition [s]", PHASE_TIME),
    "t_stage3_end": (S, "Aldebaran: stage-3 cut-off at perigee [s]", PHASE_TIME),
    **_stage(1), **_stage(2), **_stage(3),
    "stage3_speed_end": (M_S, "stage-3 speed at cut-off (perigee) [m/s]", positive(ESCAPE, SPEED_WHY)),
    "shock_stage1_dv": (M_S, "Aldebaran: velocity step along the velocity at t_stage1_end (separation shock) [m/s]",
                        real(-100, 100, "a separation shock is below 1 m/s; 100 m/s is a burn, not a shock")),
    "shock_stage2_dv": (M_S, "Aldebaran: velocity step along the velocity at t_stage3_start (jettison shock) [m/s]",
                        real(-100, 100, "a jettison shock is below 1 m/s; 100 m/s is a burn, not a shock")),
    "circularisation_duration": (S, "Aldebaran: length of the circularisation burn from the apogee passage [s]",
                                 positive()),
    "t_spin_start": (S, "Aldebaran: start of the spin-up about body x [s]", PHASE_TIME),
    "t_spin_end": (S, "Aldebaran: end of the spin-up [s]", PHASE_TIME),
    "spin_rate_peak": (RAD_S, "Aldebaran: spin rate reached [rad/s]", RATE),
    "t_turn_start": (S, "Aldebaran: start of the final turn [s]", PHASE_TIME),
    "t_turn_end": (S, "Aldebaran: end of the final turn [s]", PHASE_TIME),
    "turn_angle": (RAD, "Aldebaran: angle of the final turn [rad]", ANGLE),
    "turn_rate_peak": (RAD_S, "Aldebaran: peak rate of the final turn, within [turn_angle/T, 2 turn_angle/T] [rad/s]",
                       RATE),
    "site_latitude": (RAD, "stationary site (and the laboratory motions' position at t = 0): geodetic latitude [rad]",
                      real(-math.pi / 2, math.pi / 2, "a latitude, in radians")),
    "site_longitude": (RAD, "site longitude [rad]", ANGLE),
    "site_height": (M, "site ellipsoidal height [m]", ALTITUDE),
    "site_roll": (RAD, "site attitude, body from local NED (yaw, then pitch, then roll): roll [rad]", ANGLE),
    "site_pitch": (RAD, "site attitude: pitch [rad]", ANGLE),
    "site_yaw": (RAD, "site attitude: yaw [rad]", ANGLE),
    "earth_rotation_angle0": (RAD, "angle from ECI x to ECEF x at t = 0 [rad]", ANGLE),
    "rotation_rate_x": (RAD_S, "rotation motion: constant body rate about body x [rad/s]", RATE),
    "rotation_rate_y": (RAD_S, "rotation motion: constant body rate about body y [rad/s]", RATE),
    "rotation_rate_z": (RAD_S, "rotation motion: constant body rate about body z [rad/s]", RATE),
    "coning_half_angle": (RAD, "coning motion: half-angle of the cone [rad]",
                          real(0, math.pi / 2, "a cone's half-angle, in radians")),
    "coning_angular_frequency": (RAD_S, "coning motion: angular frequency of the coning, 2 pi times its frequency "
                                        "[rad/s]", FREQUENCY),
    "sculling_angle_amplitude": (RAD, "sculling motion: amplitude of the angular oscillation [rad]",
                                 real(-math.pi / 2, math.pi / 2, "an oscillation's amplitude, in radians")),
    "sculling_displacement_amplitude": (M, "sculling motion: amplitude of the linear oscillation [m]",
                                        real(-100, 100, "a vibration's displacement, not a trajectory")),
    "sculling_angular_frequency": (RAD_S, "sculling motion: angular frequency of both oscillations, 2 pi times "
                                          "their frequency [rad/s]", FREQUENCY),
    "orbit_altitude": (M, "circular orbit: altitude above the WGS84 semi-major axis [m]",
                       FLIGHT_ALTITUDE),
    "orbit_inclination": (RAD, "circular orbit: inclination [rad]", real(0, math.pi, "an inclination, in radians")),
    "orbit_raan": (RAD, "circular orbit: right ascension of the ascending node [rad]", ANGLE),
    "orbit_argument_of_latitude": (RAD, "circular orbit: argument of latitude at t = 0 [rad]", ANGLE),
    "replay_file": (None, "replay motion: CSV file of the truth in the format of replay_frame (SI units, angles "
                          "in replay_angle_unit); a scenario's path is relative to its .ssd",
                    text("a CSV file, read and checked when the block is built")),
    "replay_frame": (None, "replay motion: frame of replay_file: eci (time,x,y,z,vx,vy,vz[,q0..q3 = q_bi]), ecef "
                           "(the same columns in ECEF, q_be) or geodetic (time,latitude,longitude,height,v_n,v_e,v_d"
                           "[,roll,pitch,yaw from NED]); ECEF to ECI by earth_rotation_angle0",
                     one_of(*FORMATS)),
    "replay_angle_unit": (None, "replay motion: unit of the file's latitude, longitude, roll, pitch, yaw: rad | deg",
                          one_of(*ANGLE_UNITS)),
    "replay_attitude_check": (None, "replay motion: refuse a file whose body x is more than 60 degrees from its "
                                    "velocity on most moving samples (false: a vehicle not flying along body x)",
                              boolean()),
    "attitude_law": (None, "Aldebaran: attitude law superposed on the profile's attitude: none | sine "
                           "(A sin(2 pi tau/P) under a Hann window over [start, end]) | ramp (0 to A over P, hold, "
                           "A to 0 over P)", one_of(*ATTITUDE_LAWS)),
    "attitude_law_axis": (None, "attitude law: body axis of the rate, 1, 2, 3 = x (along the thrust), y, z",
                          one_of(1, 2, 3)),
    "attitude_law_rate": (RAD_S, "attitude law: A, the sine amplitude or the ramp peak [rad/s]", RATE),
    "attitude_law_period": (S, "attitude law: P, the sine period or the ramp length [s]", positive()),
    "attitude_law_start": (S, "attitude law: start [s]", real()),
    "attitude_law_end": (S, "attitude law: end [s]", real()),
}


class TrajectoryPorts(Ports):
    model_name = "Trajectory"
    description = "Truth trajectory: Aldebaran mission, test motions, replay (insfmu issue 3)"
    inputs = {}
    outputs = {**{name: Port(size, float, *OUTPUT_PORTS[name]) for name, size in OUTPUTS.items()},
               "t": Port(None, float, "time of the outputs [s]: downstream blocks tag with it", S)}
    variable_step = True

    @classmethod
    def parameters(cls):
        return {name: (value, PARAMETERS[name][1], PARAMETERS[name][0]) for name, value in default_parameters().items()}

    @classmethod
    def domains(cls):
        return {name: PARAMETERS[name][2] for name in default_parameters()}

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        self.out = PortArrays(self.outputs, n_runs)
        # the block writes its rows (outputs in this order, then t) into the flat array
        self.block = TrajectoryBlock(parameters, n_runs=n_runs, row=self.out.flat[float])
        motion = self.block.motion
        first = getattr(motion, "t_start", -np.inf)
        if start_time < first or (stop_time is not None and stop_time > motion.t_end * (1 + 1e-12)):
            source = f"the replay file {motion.path}" if hasattr(motion, "path") else f"the motion {parameters['motion']!r}"
            raise ValueError(f"Trajectory: {source} covers [{first!r}, {motion.t_end!r}] s, the run "
                             f"[{start_time!r}, {stop_time!r}] s: give data over the whole run or a stop time "
                             f"within it")
        self.start_time = start_time
        self.views = self.out.views

    def start(self, inputs):
        self.block.outputs_at_start(self.start_time)
        return self.views

    def step(self, t, h, inputs):
        self.block.step(t, h)
        return self.views

    def ticks(self, inputs):
        return Ticks(trajectory_tick, lambda first, stop, times, h_base: self.block.tick_state())
