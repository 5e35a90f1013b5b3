# The two commands of the README: `make demo` and `make test`.
# Both create .venv/ at the repo root on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# The project's own modules, byte-compiled before each command: where PYTHONDONTWRITEBYTECODE is set (as on
# this machine, CI included) no process writes them, and each process of a fleet compiled every module it
# imported at its start (a 0.1 s Case 1 `fleet up`: 0.85x the CPU with them, measured). Only files changed
# since the last run are compiled again. (The Docker image needs none of this: pip compiles what it installs.)
BYTECODE := $(PY) -m compileall -q comms fleet gcs scenario sim vehicles  # 0.4 s from nothing here
# The compiled twins of the hot modules (comms/native.py: mypyc, into build/native/), built again only when
# one of their sources changed (55 s from nothing here, 0.06 s when current); without a C compiler the
# sources run, with a line saying so.
NATIVE := FLEET_NATIVE=0 $(PY) -m comms.native_build --if-available  # the build runs the sources: no stale warning

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,cluster,native]'
	touch $(STAMP)

demo: $(STAMP)
	$(BYTECODE)
	$(NATIVE)
	$(VENV)/bin/fleet up scenarios/case1.toml --out runs/demo-case1

# One worker per core (pytest-xdist), each test handed out as a worker frees up: most of the suite is
# fleets of processes and real-time runs that leave a core idle for much of their wall time.
test: $(STAMP)
	$(BYTECODE)
	$(NATIVE)
	$(PY) -m pytest --numprocesses auto --dist worksteal

# Every benchmark, each writing runs/bench/NAME.json; then every table and runs/bench/scaling.png
# (docs/performance.md).
bench: $(STAMP)
	$(BYTECODE)
	$(NATIVE)
	$(PY) benchmarks/bench_inmemory.py
	$(PY) benchmarks/bench_distributed.py
	$(PY) benchmarks/bench_cpu_split.py
	$(PY) benchmarks/bench_realtime.py
	$(PY) benchmarks/bench_links.py
	$(PY) benchmarks/bench_framing.py
	$(PY) benchmarks/bench_signing.py
	$(PY) benchmarks/bench_receive.py
	$(PY) benchmarks/bench_scenario_load.py
	$(PY) benchmarks/report.py

clean:
	rm -rf $(VENV) runs build
