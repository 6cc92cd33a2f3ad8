# Set-up and the two everyday commands: `make demo` (the main job) and `make test`.
# Both create and fill the virtual environment when it is missing.
#
# TORCH_SPEC is installed before the package, so that the package's torch range is already met:
# the default is the CPU build this project develops on. On a GPU machine use e.g.
#   make test TORCH_SPEC="torch==2.13.0" TORCH_PIP_ARGS="--index-url <your CUDA wheel index>"
# and TORCH_SPEC= (empty) lets pip choose.
PYTHON ?= python3
VENV ?= .venv
TORCH_SPEC ?= torch==2.13.0
TORCH_PIP_ARGS ?=
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv demo acronym test test-all lint sim-examples clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	if [ -n "$(TORCH_SPEC)" ]; then $(PY) -m pip install -q "$(TORCH_SPEC)" $(TORCH_PIP_ARGS); fi
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m vsigd demo

# the real benchmark: 97 ACRONYM objects from ../shared/data/acronym_subset (at most 2 h on 2 cores)
acronym: $(STAMP)
	$(PY) -m vsigd demo --preset acronym

test: $(STAMP)
	$(PY) -m pytest

test-all: $(STAMP)
	$(PY) -m pytest -m ''

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf runs outputs reports lightning_logs wandb .pytest_cache
