# The two commands a newcomer needs: `make run` (the default scenario) and `make test`.
# Each creates .venv if it is missing and installs what it needs into it first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: run test bench clean browser bytecode

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml setup.py src/octopod/_nekernel.pyx src/octopod/_feaskernel.pyx src/octopod/_kinkernel.pyx src/octopod/_actkernel.pyx src/octopod/_blockkernel.pyx | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml setup.py src/octopod/_nekernel.pyx src/octopod/_feaskernel.pyx src/octopod/_kinkernel.pyx src/octopod/_actkernel.pyx src/octopod/_blockkernel.pyx | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(VENV)/.installed

# the package's bytecode, written ahead (an environment with PYTHONDONTWRITEBYTECODE, as this
# project's machines, would compile every module from source at every run: 0.08 s; issue 12);
# only changed files are compiled again
bytecode: $(VENV)/.installed
	@$(BIN)/python -m compileall -q src/octopod >/dev/null

run: $(VENV)/.installed bytecode
	$(BIN)/octopod run --force

test: $(VENV)/.installed-test browser bytecode
	$(BIN)/python -m pytest -q

# the report's browser test drives the system's Chromium (Debian packages), installed if missing
browser:
	@command -v chromium >/dev/null && command -v chromedriver >/dev/null || \
		(apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium chromium-driver)

bench: $(VENV)/.installed-test bytecode
	$(BIN)/python benchmarks/rates.py
	$(BIN)/python benchmarks/solver.py
	$(BIN)/python benchmarks/dynamics.py
	$(BIN)/python benchmarks/kinematics.py
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/sweep.py

clean:
	rm -rf $(VENV) runs
