"""Compiling ahead: on an empty kernel cache, :func:`insfmu.cosim.warmup.compile_kernels`
compiles every kernel the default chain's runs call, of one lane and of more, so that the
runs compile none (numba's own compile events, counted in a fresh process)."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

WARM = """
import sys
from insfmu.cosim import ssp
from insfmu.cosim.warmup import compile_kernels
compile_kernels(ssp.load(sys.argv[1]), sys.stdout, lanes=(1, 2), workers=2)
"""

RUN = """
import dataclasses, sys
from fractions import Fraction
from numba.core import event
from insfmu.cosim import ssp
from insfmu.cosim.batch import run_lanes, run_seeds
scenario = ssp.load(sys.argv[1])
scenario = dataclasses.replace(scenario.with_parameters({"Strapdown": {"t_velocity_update": 0.5}}),
                               stop_time=Fraction(2))
with event.install_recorder("numba:compile") as recorder:
    run_lanes(scenario, run_seeds(0, 1))   # an FMU's block, or a batch worker's of one lane
    run_lanes(scenario, run_seeds(0, 2))   # a batch worker's of more
print(sorted({e.data["dispatcher"].py_func.__qualname__ for _, e in recorder.buffer if e.is_start}))
"""


def _python(code: str, cache: Path) -> str:
    done = subprocess.run([sys.executable, "-c", code, str(ROOT / "scenarios" / "aldebaran")],
                          env={**os.environ, "INSFMU_CACHE": str(cache)}, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_a_run_after_compiling_ahead_compiles_nothing(tmp_path):
    cache = tmp_path / "numba"
    said = _python(WARM, cache)
    for block in ("Trajectory[1]", "Mount[1]", "ImuSensor[1]", "ImuSensor[2]", "SensorCorrection[2]", "Gnss[2]"):
        assert f" {block} " in said
    assert "not ahead" not in said and "Trajectory[2]" not in said   # alike in every run: stepped once
    assert "compiled in" in said and any(cache.rglob("*.nbi"))
    assert _python(RUN, cache).strip() == "[]"
    # the control: the same run on an empty cache compiles the kernels itself
    assert "step" in _python(RUN, tmp_path / "empty")
