# vdanim — every set-up step lives here, so a fresh machine needs only python3 and make.
#   make demo    run the main job on the bundled example
#   make test    lint + the whole test suite
#   make bench   every benchmark in bench/, printed as one table
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
BSTAMP := $(VENV)/.installed-bench

.PHONY: demo test lint bench clean sysdeps

$(VENV)/bin/python:
	@python3 -m venv $(VENV) 2>/dev/null || { \
	  echo "python3 -m venv failed: the venv module is missing."; \
	  if command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ]; then \
	    echo "installing python3-venv with apt-get ..."; \
	    apt-get update -qq && apt-get install -y -qq python3-venv && python3 -m venv $(VENV); \
	  else echo "install it with: sudo apt-get install python3-venv"; exit 1; fi; }

# the renderer's system libraries (EGL + Mesa); installs what is missing when run as root
sysdeps:
	@bash scripts/install-system-deps.sh

$(STAMP): $(VENV)/bin/python pyproject.toml | sysdeps
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	@touch $@

$(BSTAMP): $(STAMP)
	$(PY) -m pip install -q -e '.[dev,bench]'
	@touch $@

demo: $(STAMP)
	$(VENV)/bin/vdanim demo

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests bench examples

test: lint
	$(PY) -m pytest -q

bench: $(BSTAMP)
	$(PY) bench/run.py

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info
