# sfdqn: the two commands a newcomer needs are `make book` and `make test`.
# Both create .venv from environment.lock when it is missing or out of date, then install the
# package; a second run with an up-to-date .venv skips the install.

PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.sfdqn-installed
# The CPU build of torch 2.13.0 is installed from a local wheel directory when one exists.
WHEELS ?= /opt/wheels
PIP_LINKS := $(if $(wildcard $(WHEELS)),--find-links $(WHEELS),)

.PHONY: all venv book book-full test lint lock clean help d3rlpy-env d3rlpy-lock
all: help

help:
	@echo "make book  - run sfdqn reproduce, execute every notebook, render the book to _build/html/"
	@echo "make book-full - the same book with every long study run first (hours on two cores)"
	@echo "make test  - ruff, pytest, and every notebook under nbval in the smoke preset"
	@echo "make lock  - recompile environment.lock from requirements.in"
	@echo "make d3rlpy-env - .venv-d3rlpy/, d3rlpy 2.8.1 beside the package (benchmarks/d3rlpy/)"

venv: $(STAMP)

$(STAMP): environment.lock tools.lock pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	@# uv (tools.lock, hash-checked) installs the lock in parallel; pip when uv cannot be had
	@if $(BIN)/python -m pip install --quiet --disable-pip-version-check --require-hashes \
		--no-deps -r tools.lock; then \
		$(BIN)/uv pip install --quiet --python $(BIN)/python --require-hashes --no-deps \
			$(PIP_LINKS) -r environment.lock; \
	else \
		$(BIN)/python -m pip install --quiet --disable-pip-version-check --require-hashes \
			--no-deps --no-compile $(PIP_LINKS) -r environment.lock; \
	fi
	@# bytecode for every package on all cores (imports take half the time with it; a few files
	@# of the packages' own tests do not compile: as pip, skip them)
	@$(BIN)/python -m compileall -q -j 0 $(VENV)/lib > /dev/null 2>&1 || true
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps -e .
	@touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks notebooks
	$(BIN)/ruff format --check src tests benchmarks

# pytest-xdist: one worker per core (TEST_WORKERS), each test file on one worker (its
# module-scoped fixtures are built once); the notebooks likewise, each in its own kernel.
# The tests' base temporary folder is named (and emptied by pytest at the start): the notebooks
# then read the complete smoke store the tests made there (tests/conftest.py) rather than
# running the smoke reproduce again.
TEST_WORKERS ?= auto
TEST_TMP := .pytest-tmp
test: lint
	$(BIN)/pytest -n $(TEST_WORKERS) --dist loadfile --basetemp=$(TEST_TMP)
	SFDQN_PRESET=smoke SFDQN_DATA_DIR=$(CURDIR)/$(TEST_TMP)/smoke-reference \
		$(BIN)/pytest -n $(TEST_WORKERS) --dist loadfile --nbval-lax notebooks/

# PRESET=smoke builds the same book from the small preset in a few minutes (for checking).
# --all: Sphinx would otherwise skip (and not re-execute) pages whose source did not change.
# book/build.py is `jupyter-book build` with the chapters executed in parallel processes
# (SFDQN_BOOK_JOBS of them, default min(2 x cores, 8)).
PRESET ?= companion
# The companion book also runs the reduced conditions map (chapter 10; about 2 minutes).
book: $(STAMP)
	$(BIN)/sfdqn reproduce --preset $(PRESET)
	$(if $(filter companion,$(PRESET)),$(BIN)/sfdqn sweep sweeps/reduced-map.toml)
	SFDQN_PRESET=$(PRESET) $(BIN)/python book/build.py . --all --config book/_config.yml \
		--toc book/_toc.yml -W --keep-going
	@echo "The book is at _build/html/index.html"

# The long studies `make book` leaves out, each shown there as a box with its command
# (sfdqn.plotting.book.FULL_BOOK_STUDIES); each reuses what is already complete, then the same
# chapters render with every result. The companion preset only: the sweeps are its.
book-full: $(STAMP) d3rlpy-env
	$(BIN)/sfdqn reproduce --preset companion
	$(BIN)/sfdqn sweep sweeps/reduced-map.toml
	$(BIN)/sfdqn sweep sweeps/conditions-map.toml
	$(BIN)/sfdqn map-closed-loop sweeps/conditions-map.toml --workers 2
	$(BIN)/sfdqn sweep sweeps/learner-readings.toml
	$(BIN)/sfdqn sweep sweeps/finish-depth.toml
	$(BIN)/sfdqn input-study --preset companion
	$(BIN)/sfdqn input-study --preset companion --kinds raw mask centred_mask --image-only
	$(BIN)/sfdqn input-study --preset companion --sensor randomized
	$(BIN)/sfdqn input-study --preset companion --kinds centred_mask disc --seeds 0 1 2 3 4 5 6 7 8 9
	$(BIN)/sfdqn online-study --preset companion --workers 2
	$(BIN)/sfdqn lookahead --preset companion
	$(D3RLPY_VENV)/bin/python benchmarks/d3rlpy/compare.py --preset companion --workers 2
	SFDQN_PRESET=companion $(BIN)/python book/build.py . --all --config book/_config.yml \
		--toc book/_toc.yml -W --keep-going
	@echo "The full book is at _build/html/index.html"

# UPGRADE=--upgrade moves every pin to the newest release; without it the lock keeps its pins.
lock:
	uv pip compile requirements.in --generate-hashes --find-links $(WHEELS) \
		--python-version 3.11.7 --python-platform x86_64-manylinux_2_28 $(UPGRADE) \
		-o environment.lock

clean:
	rm -rf _build .pytest_cache .pytest-tmp .ruff_cache .hypothesis

# The d3rlpy comparison's own environment (benchmarks/d3rlpy/README.md): d3rlpy 2.8.1 pins
# gymnasium==1.0.0 and needs gym, so it stays out of environment.lock. Hash-checked like .venv.
D3RLPY_VENV := .venv-d3rlpy
D3RLPY_LOCK := benchmarks/d3rlpy/requirements.lock
d3rlpy-env: $(D3RLPY_VENV)/.sfdqn-installed

$(D3RLPY_VENV)/.sfdqn-installed: $(D3RLPY_LOCK) tools.lock pyproject.toml
	@test -x $(D3RLPY_VENV)/bin/python || $(PYTHON) -m venv $(D3RLPY_VENV)
	$(D3RLPY_VENV)/bin/python -m pip install --quiet --disable-pip-version-check --require-hashes \
		--no-deps -r tools.lock
	$(D3RLPY_VENV)/bin/uv pip install --quiet --python $(D3RLPY_VENV)/bin/python --require-hashes \
		--no-deps $(PIP_LINKS) -r $(D3RLPY_LOCK)
	$(D3RLPY_VENV)/bin/python -m pip install --quiet --disable-pip-version-check --no-deps -e .
	@touch $@

d3rlpy-lock:
	uv pip compile benchmarks/d3rlpy/requirements.in --generate-hashes --find-links $(WHEELS) \
		--python-version 3.11.7 --python-platform x86_64-manylinux_2_28 $(UPGRADE) \
		-o $(D3RLPY_LOCK)
