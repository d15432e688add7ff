# Two commands on a fresh machine: `make run` and `make test`. Set-up is idempotent: the venv is rebuilt only
# when setup.py, package.xml or the constraints change (stamp files), so repeated calls are fast.
# Every install takes its versions from requirements/constraints.txt (every dependency of every extra, pinned);
# `make lock` regenerates it with pip-tools, on purpose and in its own commit.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
CONSTRAINTS := requirements/constraints.txt
PIP_VERSION := 26.3.1
PIP_TOOLS_VERSION := 7.7.0
PIP_INSTALL = $(BIN)/python -m pip install --quiet -c $(CONSTRAINTS)
STAMP := $(VENV)/.stamp-$(shell cat setup.py package.xml $(CONSTRAINTS) | sha1sum | cut -c1-12)
BENCH_STAMP := $(STAMP)-bench
RUN_ARGS ?=

.PHONY: setup run test test-fast test-extras bench lock clean

setup: $(STAMP)

$(STAMP):
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet pip==$(PIP_VERSION)
	$(PIP_INSTALL) -e '.[ros,test]'
	rm -f $(VENV)/.stamp-*
	touch $@

$(BENCH_STAMP): $(STAMP)
	$(PIP_INSTALL) -e '.[ros,test,bench]'
	touch $@

run: $(STAMP)
	$(BIN)/fuzzy_q train --out runs/latest $(RUN_ARGS)

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports --no-cache
	$(BIN)/python -m pytest --durations=15 -m "not bench" test/unit test/ros test/e2e

# The unit tier without its tests marked `slow` (eval, compress and the API example in child processes, the quick
# learning bench, the dense design): under a minute on a 2-core machine. `make test` still runs every unit test.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow" test/unit

# The tests marked `bench`, which need the bench extra (SB3 and CPU torch, a large install that `make test` does not
# make): .ci/run runs them after `make test`, so that CI runs every test there is.
test-extras: $(BENCH_STAMP)
	$(BIN)/python -m pytest --durations=15 -m bench test/unit test/ros test/e2e

bench: $(BENCH_STAMP)
	$(BIN)/fuzzy_q bench all --out bench/results

# The README's picture: rerun's web viewer opening the recording of `make run`, in headless Chromium (tools/screenshot).
.PHONY: screenshot
screenshot: $(STAMP)
	tools/screenshot/run.sh runs/latest/fuzzy_q.rrd docs/img/recording.png

# Regenerate the constraints from setup.py's extras with the newest versions of the day (pip-tools in its own venv,
# so the lock tool does not pin itself into the project's venv); then run `make test` and commit the refresh alone.
lock:
	test -x .venv-lock/bin/pip-compile || $(PYTHON) -m venv .venv-lock
	.venv-lock/bin/python -m pip install --quiet pip==$(PIP_VERSION) pip-tools==$(PIP_TOOLS_VERSION)
	.venv-lock/bin/pip-compile --quiet --upgrade --all-extras --strip-extras --allow-unsafe --no-emit-index-url \
		--no-emit-find-links -o $(CONSTRAINTS) setup.py

clean:
	rm -rf $(VENV) .venv-lock build install log *.egg-info
