"""Numerical tools of the blocks' kernels: compiled kernels and their cache (``jit``),
numpy's pairwise sum reproduced in a kernel (``pairwise``), per-source random streams
(``random_streams``), packed-array offsets from one declaration (``layout``). Imports nothing of insfmu."""
