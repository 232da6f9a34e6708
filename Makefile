# Two commands do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: demo pictures test bench bench-sweep bench-tune install clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (Python 3.11 is required)"; exit 2; }
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

install: $(STAMP)

# writes renders/arc-tf-adrc.{mp4,png,json}: renders/ is git-ignored, so no tracked file changes
demo: $(STAMP)
	$(VENV)/bin/rnmujoco demo

# the pictures README.md and docs/ show, from the current code (tracked; run after a change of
# results): the demo stills at the arc's target, t = 10 s (the first 10 s rendered: the same
# frame as the whole video's still), and plan's profiles of the round trip
pictures: $(STAMP)
	$(VENV)/bin/rnmujoco demo --compare --duration 10 --out renders/pictures/arc-compare.mp4
	$(VENV)/bin/rnmujoco demo --duration 10 --out renders/pictures/arc-tf-adrc.mp4
	$(VENV)/bin/rnmujoco plan --round-trip --out renders/pictures/plan
	cp renders/pictures/arc-compare.png renders/pictures/arc-tf-adrc.png docs/img/
	cp renders/pictures/plan/plan_profiles.png docs/plan_profiles.png

# the suite on both cores (pytest-xdist; tests sharing a costly module fixture in one worker:
# tests/conftest.py), then the Ctrl-C tests alone (they time a signal)
test: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadgroup -m "not serial"
	$(PY) -m pytest -m serial

bench: $(STAMP)
	$(PY) benchmarks/plant_checks.py
	$(PY) benchmarks/damping_budget.py
	$(PY) benchmarks/linear_checks.py
	$(PY) benchmarks/bench.py
	$(PY) benchmarks/tune_bench.py

bench-sweep: $(STAMP)
	$(PY) benchmarks/sweep_bench.py

# how fast CMA-ES and DE reach 1 % of the recorded reference (about 45 min on two cores)
bench-tune: $(STAMP)
	$(PY) benchmarks/tune_convergence.py --out out/tune_convergence.json

clean:
	rm -rf $(VENV) build src/*.egg-info
