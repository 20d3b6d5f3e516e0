# Two commands on a fresh machine: `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
PIP := $(BIN)/pip install --quiet -c constraints.txt

.PHONY: demo test test-long lint format install install-dev docs clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# the demo runs the shipped SAC policy (learn extra: torch CPU 2.13.0 via constraints.txt)
# and the twin's perch phase in its report (twin extra: mujoco)
$(VENV)/.installed: $(BIN)/python pyproject.toml constraints.txt
	$(PIP) -e '.[learn,twin]'
	touch $@

# dev pulls in every extra: learn, twin and cluster (Ray, for the sweep's ray backend tests)
$(VENV)/.installed-dev: $(BIN)/python pyproject.toml constraints.txt
	$(PIP) -e '.[dev]'
	touch $@ $(VENV)/.installed

install: $(VENV)/.installed
install-dev: $(VENV)/.installed-dev

demo: $(VENV)/.installed
	$(BIN)/tetherperch demo

# pytest writes its workers' and subprocesses' bytecode (.pyc, git-ignored) where the shell
# says not to: each of them otherwise compiles every test module and source again (6 s a worker)
test: $(VENV)/.installed-dev
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/lint-imports --no-cache
	$(BIN)/mypy
	$(MKDOCS)
	env -u PYTHONDONTWRITEBYTECODE $(BIN)/python -m pytest -q -n 2 --dist loadfile

# the docs site (mkdocs.yml) into site/: a broken link, anchor or docstring fails it
MKDOCS = NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet
docs: $(VENV)/.installed-dev
	$(MKDOCS)

# the property test on whole twin missions and reports (tests/test_hostile_long.py)
test-long: $(VENV)/.installed-dev
	$(BIN)/python -m pytest -q -n 2 --dist load -m long

lint: $(VENV)/.installed-dev
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

format: $(VENV)/.installed-dev
	$(BIN)/ruff format src tests benchmarks
	$(BIN)/ruff check --fix src tests benchmarks

clean:
	rm -rf $(VENV) tetherperch-out .pytest_cache site
