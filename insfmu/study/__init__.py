"""Studies of runs: navigation errors and requirements (``analysis``), the report
(``report``), Monte Carlo campaigns and their files and cluster (``campaign``,
``campaign_file``, ``campaign_cluster``), the source's validation set
(``validation_report``) and the regression references (``regression``). Stands on
:mod:`insfmu.cosim` and the block folders; only :mod:`insfmu.cli` is above it."""
