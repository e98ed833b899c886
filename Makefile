# gesture-teleop: the README's two commands are `make demo` and `make test`.
# Each does its own set-up on a fresh Debian machine: apt packages, the .venv/, the models.

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# uv from PATH, else the uv package of $(PYTHON) (installed from PyPI on first use)
UV ?= $(shell command -v uv 2>/dev/null || echo "$(PYTHON) -m uv")
# libsystemd-dev + pkg-config build systemd-python; iproute2/util-linux give the private
# network namespaces the transport tests use; systemd gives systemd-analyze for unit checks;
# chromium renders the preview page in the browser test.
APT_PACKAGES := libsystemd-dev pkg-config iproute2 util-linux systemd chromium

# our own packages and scripts (the editable install runs them from here)
OWN_CODE := protocol daemon sim_endpoint common router tools training tests demo bench

.PHONY: all setup apt venv models demo demo-protocol test lint format bench clean

all: test

setup: apt venv models

apt:
	@missing=$$(for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "apt: installing $$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	  else \
	    echo "Missing Debian packages. Run:  sudo apt-get install -y $$(echo $$missing)"; exit 1; \
	  fi; \
	fi

venv: $(BIN)/.synced

$(BIN)/.synced: pyproject.toml uv.lock
	@$(UV) --version >/dev/null 2>&1 || $(PYTHON) -m pip install --quiet uv
	# bytecode compiled once: every test starts daemons, endpoints and CLIs, and where
	# PYTHONDONTWRITEBYTECODE is set (CI here) each would compile numpy/mediapipe again
	$(UV) sync --frozen --all-extras --compile-bytecode --python $(PYTHON)
	@$(BIN)/python -c "import cv2, sys; gui = [l for l in cv2.getBuildInformation().splitlines() if 'GUI:' in l]; print('cv2', cv2.__version__, gui[0].strip() if gui else 'GUI: none')"
	@touch $@

models: venv
	$(BIN)/gesture-daemon models fetch

lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m gesture_teleop.tools.typecheck

format: venv
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

# Two passes, each on both cores (pytest-xdist): the pure CPU unit tests (marker `parallel`),
# a file per worker; then the rest, where one worker runs the tests that run real-time
# processes or measure the clock, one at a time as in a serial run, and the other runs the
# light ones (CPU work on fixed inputs) beside them; a test marked `exclusive` runs alone
# (tests/conftest.py). Both passes always run.
test: setup lint
	@$(BIN)/python -m compileall -q -j 0 $(OWN_CODE) >/dev/null
	@status=0; \
	echo "$(BIN)/pytest -n 2 --dist loadfile -m parallel tests/unit"; \
	$(BIN)/pytest -n 2 --dist loadfile -m parallel tests/unit || status=$$?; \
	echo "$(BIN)/pytest -n 2 --dist loadgroup -m 'not parallel'"; \
	$(BIN)/pytest -n 2 --dist loadgroup -m "not parallel" || status=$$?; \
	exit $$status

demo: setup
	$(BIN)/python demo/teleop_demo.py

demo-protocol: setup
	$(BIN)/python demo/run_demo.py

bench: setup
	for b in bench/*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) demo-out .pytest_cache .ruff_cache .mypy_cache
