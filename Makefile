# make install | test | demo | synth   (each installs what it needs into .venv on first use)
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
WORKERS ?= 2

.PHONY: install test demo synth lint bench

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q torch==2.14.1 torchvision==0.29.1
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

demo: $(STAMP)
	$(BIN)/python -m synth num_examples=300 seed=0 out=reports/demo/hanging.h5 workers=$(WORKERS) overwrite=true
	$(BIN)/python -m synth.preview reports/demo/hanging.h5 out=reports/demo/preview.png
	$(BIN)/python -m synth.summary reports/demo/hanging.h5 out=reports/demo/summary.json > /dev/null
	@echo "demo: dataset reports/demo/hanging.h5, preview reports/demo/preview.png, summary reports/demo/summary.json"

synth: $(STAMP)
	$(BIN)/python -m synth dataset=hanging preset=thesis num_examples=15000 seed=0 out=data/hanging.h5 workers=$(WORKERS)

bench: $(STAMP)
	$(BIN)/python bench/synth_hanging.py

lint: $(STAMP)
	$(BIN)/ruff check .
