# Every target sets itself up from nothing: a virtual environment in .venv/ with the
# project installed (editable) from pyproject.toml. Only python3 and pip are needed.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DEMO_OUT ?= demo-out
# install: where the service's venv goes, and a staging root (empty: this system)
PREFIX  ?= /opt/robot-app
DESTDIR ?=

.PHONY: demo graph-demo test bench reliability lint clean venv install

venv: $(STAMP)

# --no-compile: byte-compiling every installed file up front (scipy, scikit-image, ...)
# took about 40 % of the set-up; Python compiles the modules a run imports, once, instead
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-compile -e '.[dev]'
	touch $(STAMP)

# the paper's office experiment (Fig. 9): the stool blocks the short way from start to goal
DEMO_SCENE ?= config/scenes/office.toml
DEMO_FROM  ?= 2.0 2.4
DEMO_TO    ?= 4.2 1.6

demo: $(STAMP)
	$(BIN)/robot-app experiment $(DEMO_SCENE) --from $(DEMO_FROM) --to $(DEMO_TO) \
	    --out $(DEMO_OUT) > $(DEMO_OUT).json
	@echo "demo: the experiment's JSON is in $(DEMO_OUT).json, its pictures in $(DEMO_OUT)/"

graph-demo: $(STAMP)
	$(BIN)/robot-app demo --out $(DEMO_OUT)

# two workers (CI's two cores); the longest tests go first so neither waits at the end
test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2

# the reliability campaign: fuzzing, kills during exploration, a 2 h simulated soak (long:
# about an hour); SHORT=1 for the quick form
reliability: $(STAMP)
	$(BIN)/python bench/reliability.py $(if $(SHORT),--short,)

bench: $(STAMP)
	$(BIN)/python bench/graph_bench.py
	$(BIN)/python bench/foam_bench.py
	$(BIN)/python bench/driver_bench.py
	$(BIN)/python bench/haptic_bench.py
	$(BIN)/python bench/mapping_bench.py
	$(BIN)/python bench/scene_bench.py
	$(BIN)/python bench/sim_bench.py
	$(BIN)/python bench/process_bench.py
	$(BIN)/python bench/experiment_bench.py
	$(BIN)/python bench/recording_bench.py
	$(BIN)/python bench/robustness.py

lint: $(STAMP)
	$(BIN)/ruff check robot_app drivers sim behaviors tests bench

# The systemd service (as root): venv in $(PREFIX)/venv, unit, udev rules, sysusers
# entry, /etc/robot-app/robot.toml if absent. See systemd/README.md.
install:
	DESTDIR='$(DESTDIR)' PREFIX='$(PREFIX)' PYTHON='$(PYTHON)' sh systemd/install.sh

clean:
	rm -rf $(VENV) $(DEMO_OUT) build *.egg-info
