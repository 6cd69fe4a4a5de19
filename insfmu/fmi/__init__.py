"""What makes a block an FMU, and the FMI calls of a host. The block interface with no FMI
in it (``ports``: parameters, inputs, outputs and their flat arrays; ``domains``; ``units``;
``seeding``; ``ssv`` parameter sets), the pythonfmu adapter (``slave``, its FMU states
``state``, ``pythonfmu_layer``), the build (``build``) and what a host must check and call
(``bundles``, ``host_env``, ``calls``). Imports :mod:`insfmu.numerics` at most; the block
folders stand on this layer."""
