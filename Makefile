# insfmu — the two commands a newcomer needs are `make run` and `make test` (see README).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
SCENARIO ?= scenarios/aldebaran
STOP ?=
JOBS ?= 2
DRAWS ?=
SOURCES := $(wildcard insfmu/*.py insfmu/*/*.py trajectory_fmu/* imu_fmu/* nav_fmu/* gnss_fmu/*)

.PHONY: install fmus run test validate bench clean

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

fmus: fmus/.built

fmus/.built: $(VENV)/.installed $(SOURCES)
	mkdir -p fmus
	$(VENV)/bin/insfmu build --dest fmus
	touch $@

run: fmus
	$(VENV)/bin/insfmu run $(SCENARIO) --report $(if $(STOP),--stop-time $(STOP))

test: fmus
	$(PY) -m pytest -q

validate: fmus
	$(PY) -m insfmu.study.validation_report --jobs $(JOBS) $(if $(STOP),--stop-time $(STOP)) $(if $(CASES),--cases $(CASES)) $(if $(DRAWS),--draws $(DRAWS))

bench: fmus
	$(PY) benchmarks/bench_master.py
	$(PY) benchmarks/bench_chain.py
	$(PY) benchmarks/bench_blocks.py
	$(PY) benchmarks/bench_batch.py

clean:
	rm -rf fmus results $(VENV) *.egg-info .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
