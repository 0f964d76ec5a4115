# Quick start: `make demo` and `make test` create the virtual environment on first use.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast browser lint bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/robosquad demo

# The viewer's browser tests drive Debian's chromium (Playwright cannot download a
# browser here); installed with apt-get when it is missing.
browser:
	@test -x /usr/bin/chromium || { SUDO=""; [ "$$(id -u)" -eq 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y chromium; }

test: $(STAMP) browser
	$(PY) -m pytest -q

# the inner loop: everything but the tests marked slow (make test runs them all)
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

# ruff, then mypy on the packages [tool.mypy] in pyproject.toml names (strict there)
lint: $(STAMP)
	$(VENV)/bin/ruff check src tests
	$(VENV)/bin/mypy

bench: $(STAMP)
	$(PY) -m robosquad.bench --json bench.json

clean:
	rm -rf $(VENV) build dist .pytest_cache out
