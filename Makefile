# interseg — make targets. `make demo` runs the main job, `make test` the tests (fresh machine OK).
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
INTERSEG := $(VENV)/bin/interseg
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
OUT ?= out

.PHONY: setup test test-fast demo bench measure-tracking measure-static fixtures contact-sheet real-contact-sheet train experiment experiment-small clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	bash scripts/setup.sh $(VENV)
	touch $@

test: setup
	$(PY) -m pytest -n 2 -q

test-fast: setup
	$(PY) -m pytest -n 2 -q -m "not slow"

demo: setup
	bash scripts/demo.sh $(OUT)/demo

bench: setup
	$(PY) -m bench.run --out $(OUT)/bench

measure-tracking: setup
	mkdir -p $(OUT) && $(PY) -m bench.measure_tracking --seeds 30 --json $(OUT)/tracking.json

fixtures: setup
	bash scripts/make_fixtures.sh fixtures/bags

contact-sheet: setup
	$(PY) scripts/contact_sheet.py fixtures/bags/sim_6obj_motion.mcap docs/contact_sheet.png

real-contact-sheet: setup
	$(PY) scripts/real_contact_sheet.py ../shared/real-rgbd docs/real_rgbd_overlays.png

measure-static: setup
	mkdir -p $(OUT) && $(PY) -m bench.measure_static --sim 20 --json $(OUT)/static.json

train: setup
	bash scripts/train.sh $(OUT)/train

experiment: setup
	bash scripts/experiment.sh $(OUT)/experiment

experiment-small: setup
	$(INTERSEG) evaluate --episodes 2 --policies static,random,heuristic,svm,maxent,maxent-fg --objects 3-5 --max-actions 4 --train-episodes 4 --jobs 2 --out $(OUT)/experiment-small

clean:
	rm -rf $(OUT) .pytest_cache
