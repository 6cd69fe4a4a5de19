"""The Trajectory block's interface (:class:`insfmu.ports.Ports`): every parameter of
``aldebaran.ssv`` with that file's value as its start value (:data:`PARAMETERS`: unit and
description of each), no inputs, the outputs of
:class:`trajectory_fmu.trajectory.TrajectoryBlock` and the epoch ``t`` of the outputs,
which downstream blocks tag their samples with. The block writes its outputs straight
into the ports' flat output array (one row copy per step, no copy per output). Any
sequence of step sizes works: a step of another length integrates the steps ahead again
from where the block is."""
from __future__ import annotations

from insfmu.ports import Port, PortArrays, Ports
from insfmu.units import M, M_S, M_S2, ONE, RAD, RAD_S, RAD_S2, S, Unit
from trajectory_fmu.trajectory import OUTPUTS, TrajectoryBlock, default_parameters

OUTPUT_PORTS = {
    "r_i": ("position, ECI [m]", M), "v_i": ("velocity, ECI [m/s]", M_S), "a_i": ("acceleration, ECI [m/s2]", M_S2),
    "q_bi": ("attitude quaternion ECI to body, scalar first [1]", ONE),
    "omega_ib_b": ("body angular rate [rad/s]", RAD_S), "domega_ib_b": ("body angular acceleration [rad/s2]", RAD_S2),
    "f_b": ("specific force C_bi (a_i - g), body [m/s2]", M_S2),
    "theta_b": ("running integral of omega_ib_b [rad]", RAD), "nu_b": ("running integral of f_b [m/s]", M_S),
    "dv_i": ("velocity change over the last step, ECI [m/s]", M_S),
}
#: the power laws' coefficients rdot = rdot0 + a tau^x + b tau^y: their unit depends on x, y
_POWER_A, _POWER_B = Unit("m/s^(1+x)", None), Unit("m/s^(1+y)", None)


def _stage(k: int) -> dict[str, tuple[Unit | None, str]]:
    law = f"stage-{k} radial speed rdot = rdot0 + a tau^x + b tau^y (tau from ignition)"
    return {f"stage{k}_x": (ONE, f"{law}: exponent x [1]"),
            f"stage{k}_y": (ONE, f"{law}: exponent y [1]"),
            f"stage{k}_fit": (None, f"{law}: true: a, b fitted to stage{k}_altitude_end and stage{k}_rdot_end; "
                                    f"false: stage{k}_a, stage{k}_b as given"),
            f"stage{k}_a": (_POWER_A, f"{law}: a, the source's value (used when stage{k}_fit is false) "
                                      f"[m/s^(1+x)], x = stage{k}_x"),
            f"stage{k}_b": (_POWER_B, f"{law}: b, the source's value (used when stage{k}_fit is false) "
                                      f"[m/s^(1+y)], y = stage{k}_y"),
            f"stage{k}_altitude_end": (M, f"stage-{k} altitude at cut-off, above earth_radius_profile [m]"),
            f"stage{k}_rdot_end": (M_S, f"stage-{k} radial speed at cut-off [m/s]")}


#: parameter name → (unit of a Real, or None; description), in the order of aldebaran.ssv
PARAMETERS: dict[str, tuple[Unit | None, str]] = {
    "motion": (None, "truth motion: aldebaran | stationary | rotation | coning | sculling | circular_orbit | replay"),
    "gravity_order": (None, "truth gravity in f_b: 0 point mass, 2, 3, 4 (zonal J2..Jn, insfmu.earth)"),
    "quadrature_nodes": (None, "Gauss-Legendre points per piece of the running integrals where the integrand "
                               "is not smooth (knots, ignitions)"),
    "quadrature_lobatto_nodes": (None, "Gauss-Lobatto points per piece of the regular steps; "
                                       "0: Gauss-Legendre on every step"),
    "quadrature_max_interval": (S, "longest quadrature piece of the running integrals, whatever the step [s]"),
    "earth_radius_profile": (M, "Aldebaran: Earth radius of the profile's altitudes [m]"),
    "release_altitude": (M, "Aldebaran: altitude at release [m]"),
    "release_speed": (M_S, "Aldebaran: speed at release [m/s]"),
    "release_flight_path_angle": (RAD, "Aldebaran: flight-path angle at release [rad]"),
    "free_fall_gravity": (M_S2, "Aldebaran: constant g of the free-fall law rdot = rdot0 - g tau [m/s2]"),
    "t_stage1_start": (S, "Aldebaran: end of the free fall, stage-1 ignition [s]"),
    "t_stage1_end": (S, "Aldebaran: stage-1 cut-off and separation, stage-2 ignition [s]"),
    "t_stage2_end": (S, "Aldebaran: stage-2 cut-off, start of the coast [s]"),
    "t_stage3_start": (S, "Aldebaran: stage-2 jettison, stage-3 ignition [s]"),
    "t_stage3_end": (S, "Aldebaran: stage-3 cut-off at perigee [s]"),
    **_stage(1), **_stage(2), **_stage(3),
    "stage3_speed_end": (M_S, "stage-3 speed at cut-off (perigee) [m/s]"),
    "shock_stage1_dv": (M_S, "Aldebaran: velocity step along the velocity at t_stage1_end (separation shock) [m/s]"),
    "shock_stage2_dv": (M_S, "Aldebaran: velocity step along the velocity at t_stage3_start (jettison shock) [m/s]"),
    "circularisation_duration": (S, "Aldebaran: length of the circularisation burn from the apogee passage [s]"),
    "t_spin_start": (S, "Aldebaran: start of the spin-up about body x [s]"),
    "t_spin_end": (S, "Aldebaran: end of the spin-up [s]"),
    "spin_rate_peak": (RAD_S, "Aldebaran: spin rate reached [rad/s]"),
    "t_turn_start": (S, "Aldebaran: start of the final turn [s]"),
    "t_turn_end": (S, "Aldebaran: end of the final turn [s]"),
    "turn_angle": (RAD, "Aldebaran: angle of the final turn [rad]"),
    "turn_rate_peak": (RAD_S, "Aldebaran: peak rate of the final turn, within [turn_angle/T, 2 turn_angle/T] [rad/s]"),
    "site_latitude": (RAD, "stationary site (and the laboratory motions' position at t = 0): geodetic latitude [rad]"),
    "site_longitude": (RAD, "site longitude [rad]"),
    "site_height": (M, "site ellipsoidal height [m]"),
    "site_roll": (RAD, "site attitude, body from local NED (yaw, then pitch, then roll): roll [rad]"),
    "site_pitch": (RAD, "site attitude: pitch [rad]"),
    "site_yaw": (RAD, "site attitude: yaw [rad]"),
    "earth_rotation_angle0": (RAD, "angle from ECI x to ECEF x at t = 0 [rad]"),
    "rotation_rate_x": (RAD_S, "rotation motion: constant body rate about body x [rad/s]"),
    "rotation_rate_y": (RAD_S, "rotation motion: constant body rate about body y [rad/s]"),
    "rotation_rate_z": (RAD_S, "rotation motion: constant body rate about body z [rad/s]"),
    "coning_half_angle": (RAD, "coning motion: half-angle of the cone [rad]"),
    "coning_angular_frequency": (RAD_S, "coning motion: angular frequency of the coning, 2 pi times its frequency "
                                        "[rad/s]"),
    "sculling_angle_amplitude": (RAD, "sculling motion: amplitude of the angular oscillation [rad]"),
    "sculling_displacement_amplitude": (M, "sculling motion: amplitude of the linear oscillation [m]"),
    "sculling_angular_frequency": (RAD_S, "sculling motion: angular frequency of both oscillations, 2 pi times "
                                          "their frequency [rad/s]"),
    "orbit_altitude": (M, "circular orbit: altitude above the WGS84 semi-major axis [m]"),
    "orbit_inclination": (RAD, "circular orbit: inclination [rad]"),
    "orbit_raan": (RAD, "circular orbit: right ascension of the ascending node [rad]"),
    "orbit_argument_of_latitude": (RAD, "circular orbit: argument of latitude at t = 0 [rad]"),
    "replay_file": (None, "replay motion: CSV file time,x,y,z,vx,vy,vz[,q0,q1,q2,q3] (ECI, SI units); "
                          "a scenario's path is relative to its .ssd"),
    "attitude_law": (None, "Aldebaran: attitude law superposed on the profile's attitude: none | sine "
                           "(A sin(2 pi tau/P) under a Hann window over [start, end]) | ramp (0 to A over P, hold, "
                           "A to 0 over P)"),
    "attitude_law_axis": (None, "attitude law: body axis of the rate, 1, 2, 3 = x (along the thrust), y, z"),
    "attitude_law_rate": (RAD_S, "attitude law: A, the sine amplitude or the ramp peak [rad/s]"),
    "attitude_law_period": (S, "attitude law: P, the sine period or the ramp length [s]"),
    "attitude_law_start": (S, "attitude law: start [s]"),
    "attitude_law_end": (S, "attitude law: end [s]"),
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

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        self.out = PortArrays(self.outputs, n_runs)
        # the block writes its rows (outputs in this order, then t) into the flat array
        self.block = TrajectoryBlock(parameters, n_runs=n_runs, row=self.out.flat[float])
        self.start_time = start_time
        self.views = self.out.views

    def start(self, inputs):
        self.block.outputs_at_start(self.start_time)
        return self.views

    def step(self, t, h, inputs):
        self.block.step(t, h)
        return self.views
