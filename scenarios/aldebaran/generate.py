"""Writes ``SystemStructure.ssd`` of the default scenario (DESIGN §2, issue 6) and of its
error-state filter variant ``scenarios/aldebaran-ekf`` (issue 18).

The scenario file is the data; this script only saves typing its ~100 connections and
keeps them in step with the FMUs' interfaces. Run it after an interface change and
commit the .ssd it writes:

    python scenarios/aldebaran/generate.py

Chain: Trajectory → Mount → ImuSensor → SensorCorrection → Strapdown ← Gnss ← Trajectory,
Quasar 3000 ISA, INS 200 Hz, GNSS 1 Hz fixes, temperature 0.5 Hz, default hybridisation
(position update + velocity update every 4 fixes after 137 s), seed fixed. The Gnss steps
at its own rate, 0.1 s: a divisor of its fix interval and of its 0.1 s latency, so that
each fix is released at its arrival under any master (``gnss_fmu/ports.py``).

``aldebaran-ekf``: the same chain and seed, the navigation component (still named
``Strapdown``, so that reports and campaigns find it) the StrapdownEkf FMU: the
Strapdown hybridised by the loosely coupled error-state filter (``nav_fmu/ekf.py``).
"""
from __future__ import annotations

from fractions import Fraction
from pathlib import Path

from imu_fmu.presets import read_preset
from insfmu.cosim import ssp
from insfmu.cosim.scenario import Component, Connection, Connector, Scenario
from nav_fmu.ekf import isa_noise

HERE = Path(__file__).resolve().parent
FMUS = HERE.parent.parent / "fmus"
#: scenario name → (its folder, the FMU of the component Strapdown)
VARIANTS = {"aldebaran": (HERE, "Strapdown"), "aldebaran-ekf": (HERE.parent / "aldebaran-ekf", "StrapdownEkf")}
INS_STEP = Fraction("0.005")
GNSS_STEP = Fraction("0.1")
#: bound values: the rate output carried to the window's end, for a launcher that spins about x
#: and turns about inertial axes (nav_fmu/strapdown.py, "Attitude rate")
PARAMETERS = {"Strapdown": {"rate_extrapolation": True}}
#: aldebaran-ekf: the ISA was running before the hand-over, so its quantisers' residues there are any value
#: (ImuSensor quantiser_residue_drawn: r_0 uniform in ±LSB/2, per run), and the filter's prior is the hand-over's:
#: exact (the Strapdown's initial_*_error are zero, nav_fmu/handover.py), so the attitude, velocity and position
#: priors are that zero error (1e-6 rad, 1 mm/s, 1 mm: small against all else, P positive definite) and the
#: residues' the drawn r_0's, LSB/√12 (nav_fmu/ekf_reference.py). With r_0 = 0 in every run and one trajectory, the
#: runs shared one residue and the NEES of the powered phases, one sample of it, was 5.5 and 7.3 for 9 (50 runs).
EKF_IMU = {"quantiser_residue_drawn": True}
_RESIDUES = isa_noise({**read_preset("quasar3000"), **EKF_IMU})
EKF_PRIOR = {"ekf_initial_attitude_sigma": 1e-6, "ekf_initial_velocity_sigma": 1e-3, "ekf_initial_position_sigma": 1e-3,
             **{name: _RESIDUES[name] for name in ("ekf_initial_gyro_residue_sigma", "ekf_initial_speed_residue_sigma")}}
TRUTH = ("f_b", "omega_ib_b", "domega_ib_b", "theta_b", "nu_b")
RECORDED = ("Trajectory.r_i*", "Trajectory.v_i*", "Trajectory.dv_i*", "Trajectory.phi_b*", "Trajectory.q_bi*",
            "Trajectory.omega_ib_b*", "Strapdown.*", "SensorCorrection.converged", "SensorCorrection.units_used",
            "ImuSensor.saturated", "ImuSensor.temperature_measured", "Gnss.fix_count", "Gnss.fix_valid")


def vector(name: str, size: int = 3) -> list[str]:
    return [f"{name}[{k}]" for k in range(1, size + 1)]


def links() -> list[tuple[str, str, str, str]]:
    wiring = []
    for signal in TRUTH:
        for a, b in zip(vector(signal), vector(f"{signal}_in")):
            wiring.append(("Trajectory", a, "Mount", b))
        wiring += [("Mount", a, "ImuSensor", a) for a in vector(signal)]
    wiring += [("Trajectory", "t", "Mount", "t_in"), ("Mount", "t", "ImuSensor", "t_in")]
    wiring += [("ImuSensor", a, "SensorCorrection", b) for a, b in zip(vector("dtheta"), vector("dtheta_1"))]
    wiring += [("ImuSensor", a, "SensorCorrection", b) for a, b in zip(vector("dv"), vector("dv_1"))]
    wiring += [("ImuSensor", "temperature_measured", "SensorCorrection", "temperature_1"),
               ("ImuSensor", "saturated", "SensorCorrection", "saturated_1"),
               ("ImuSensor", "valid", "SensorCorrection", "valid_1"),
               ("ImuSensor", "t", "SensorCorrection", "t_in")]
    wiring += [("SensorCorrection", a, "Strapdown", a) for a in vector("dtheta_b") + vector("dv_b")]
    wiring += [("SensorCorrection", "t", "Strapdown", "t_imu")]
    wiring += [("Trajectory", a, "Gnss", a) for a in vector("r_i") + vector("v_i") + ["t"]]
    wiring += [("Gnss", a, "Strapdown", a) for a in vector("fix_r_i") + vector("fix_v_i")
               + ["fix_t", "fix_arrival_t", "fix_count", "fix_valid"]]
    return wiring


def scenario(name: str = "aldebaran") -> Scenario:
    """The scenario ``name`` of :data:`VARIANTS`."""
    from fmpy import read_model_description
    wiring = links()
    navigation = VARIANTS[name][1]
    scenario_name = name
    names = ("Trajectory", "Mount", "ImuSensor", "SensorCorrection", "Gnss", "Strapdown")
    components = []
    for name in names:
        source = FMUS / f"{navigation if name == 'Strapdown' else name}.fmu"
        variables = {v.name: v for v in read_model_description(str(source)).modelVariables}
        used = dict.fromkeys([a for s, a, _, _ in wiring if s == name] + [b for _, _, e, b in wiring if e == name])
        connectors = tuple(Connector(v, variables[v].causality, variables[v].type) for v in used)
        ekf = navigation == "StrapdownEkf"
        parameters = {**PARAMETERS.get(name, {}), **(EKF_PRIOR if ekf and name == "Strapdown" else {}),
                      **(EKF_IMU if ekf and name == "ImuSensor" else {})}
        components.append(Component(name, source, step=GNSS_STEP if name == "Gnss" else INS_STEP,
                                    parameters=parameters, connectors=connectors))
    return Scenario(scenario_name, tuple(components), tuple(Connection(*w) for w in wiring),
                    stop_time=Fraction(3390), output_interval=Fraction("0.5"), seed=20140601, recorded=RECORDED)


def main() -> None:
    for name, (folder, _) in VARIANTS.items():
        folder.mkdir(exist_ok=True)
        print(f"wrote {ssp.save(scenario(name), folder)}")


if __name__ == "__main__":
    main()
