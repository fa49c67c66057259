# Two commands do everything on a fresh machine (Python >= 3.11):
#   make reproduce   installs usvtrack into .venv and reproduces the paper into results/paper/
#   make test        installs the test extras into .venv and runs the test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= results/paper

.PHONY: reproduce test bench sweep clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(VENV)/.installed $@

reproduce: $(VENV)/.installed
	$(BIN)/usvtrack reproduce --out $(OUT) --overwrite

# Two pytest workers (pytest-xdist), one per core of the CI machine; each test file runs on one
# worker (its module fixtures are built once); --durations lists the slowest tests, to watch the
# 15 minutes CI allows. The leaderboard test renders HTML in Debian's chromium; installed here
# where apt-get exists (CI runs as root), else that one test is skipped.
test: $(VENV)/.installed-test
	command -v chromium >/dev/null || ! command -v apt-get >/dev/null || \
		(apt-get update -qq && apt-get install -y -qq chromium) || \
		echo "chromium could not be installed: tests/test_bench.py skips the browser test"
	$(BIN)/python -m pytest -q -n 2 --dist loadfile --durations=25

bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/bench_closed_loop.py
	$(BIN)/python benchmarks/bench_reproduce.py

sweep: $(VENV)/.installed
	$(BIN)/usvtrack sweep scenarios/sweeps/predefined_time.toml --out results/predefined_time
	$(BIN)/usvtrack report results/predefined_time

clean:
	rm -rf results $(VENV)
