# Two commands on a fresh machine with Python 3.11:
#   make demo   sets up .venv and runs case study 2 (result, trajectory and figures in runs/case_study_2)
#   make test   sets up .venv and runs the test suite
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test bench clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev,gpl]"
	touch $@

demo: $(BIN)/.installed
	$(BIN)/fps-qp run experiments/case_study_2.yaml --out runs/case_study_2 --plots

test: $(BIN)/.installed
	$(BIN)/python -m pytest -q -p no:cacheprovider

bench: $(BIN)/.installed
	$(BIN)/python -m pip install --quiet -e ".[bench]"
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) runs build dist src/*.egg-info
