# insfmu — the two commands a newcomer needs are `make run` and `make test` (see README).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
SCENARIO ?= scenarios/aldebaran
STOP ?=
WORKERS ?= 2
#: the campaign files (scenarios/campaigns/NAME.toml) make validate runs before its report
CAMPAIGNS ?= validation validation_replay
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
	for name in $(CAMPAIGNS); do \
	  $(VENV)/bin/insfmu campaign scenarios/campaigns/$$name.toml --workers $(WORKERS) $(if $(STOP),--stop-time $(STOP)) || exit $$?; \
	done
	$(PY) -m insfmu.study.validation_report

bench: fmus
	$(PY) benchmarks/bench_master.py
	$(PY) benchmarks/bench_chain.py
	$(PY) benchmarks/bench_blocks.py
	$(PY) benchmarks/bench_lookahead.py
	$(PY) benchmarks/bench_batch.py

clean:
	rm -rf fmus results $(VENV) *.egg-info .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
