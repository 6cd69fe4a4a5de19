"""Physics shared by the truth and the navigation: the Earth (``earth``: WGS84, zonal
gravity, frames) and rotations (``attitude``: quaternions and the "to b from i" rule).
Imports only :mod:`insfmu.numerics`."""
