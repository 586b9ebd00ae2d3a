# Two commands on a fresh machine with Python 3.11:
#   make demo   sets up .venv with fps-qp and runs case study 2 (result, trajectory and figures in runs/case_study_2)
#   make test   sets up .venv with fps-qp and its test extras (pytest, hypothesis, numba, quadprog, viser) and runs the suite
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(BIN)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(BIN)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev,gpl,viz]"
	touch $@ $(BIN)/.installed

demo: $(BIN)/.installed
	$(BIN)/fps-qp run experiments/case_study_2.yaml --out runs/case_study_2 --plots

test: $(BIN)/.installed-test
	$(BIN)/python -m pytest -q -p no:cacheprovider

bench: $(BIN)/.installed
	$(BIN)/python -m pip install --quiet -e ".[bench]"
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) runs build dist src/*.egg-info
