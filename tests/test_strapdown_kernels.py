"""The Strapdown's kernel: the step on non-contiguous input views (the FMU's and the
batch's column slices) equals the step on contiguous copies."""
import numpy as np

from insfmu.fmi.ports import Port, PortArrays
from nav_fmu.strapdown import StrapdownBlock


def test_step_on_column_views_equals_step_on_contiguous_arrays():
    n = 3
    ports = {"dtheta_b": Port(3), "dv_b": Port(3), "fix_count": Port(None, int), "other": Port(2)}
    views = PortArrays(ports, n).views                 # column slices of flat arrays
    parameters = {"hybridisation": "free", "coning": "3-sample", "initial_v_error_i[1]": np.arange(n) * 0.1}
    on_views, on_copies = StrapdownBlock(parameters, n), StrapdownBlock(parameters, n)
    rng = np.random.default_rng(1)
    for k in range(1, 30):
        views["dtheta_b"][...] = rng.standard_normal((n, 3)) * 1e-3
        views["dv_b"][...] = rng.standard_normal((n, 3)) * 0.1
        assert not views["dtheta_b"].flags.c_contiguous
        a = on_views.step(views["dtheta_b"], views["dv_b"], 0.005 * k, views)
        b = on_copies.step(views["dtheta_b"].copy(), views["dv_b"].copy(), 0.005 * k)
        for name in ("r_i", "v_i", "q_bi", "euler", "omega_ib_b", "dv_i", "phi_b"):
            assert np.array_equal(a[name], b[name]), name
