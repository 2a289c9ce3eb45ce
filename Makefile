# vdanim — every set-up step lives here, so a fresh machine needs only python3 and make.
#   make demo    run the main job on the bundled example
#   make test    lint + the whole test suite + the web tests (web/: npm ci, build, Vitest)
#   make edit    build the editor's page and open the bundled example in `vdanim edit`
#   make bench   every benchmark in bench/, printed as one table
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
BSTAMP := $(VENV)/.installed-bench
WSTAMP := web/node_modules/.installed

.PHONY: demo test lint bench clean sysdeps node web-build web-test edit blender-venv chromium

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

# Node.js >= 18 and npm for web/; installs Debian's when missing and run as root
node:
	@bash scripts/install-node.sh

# npm ci from the committed lock file, again whenever the lock (or a package.json) is newer
$(WSTAMP): web/package-lock.json web/package.json web/vdanim-three/package.json \
          web/editor/package.json | node
	cd web && npm ci --prefer-offline --no-audit --no-fund
	@touch $@

# builds vdanim-three (dist/) and the editor's page into src/vdanim/editor/static (not committed),
# which `vdanim edit` serves
web-build: $(WSTAMP)
	cd web && npm run build

web-test: web-build
	cd web && npm test

edit: $(STAMP) web-build
	$(VENV)/bin/vdanim edit examples/mannequin

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests bench examples scripts blender

# Blender 4.5 as a Python module (bpy, Python 3.11 only) for the add-on's tests, in a venv of
# its own: bpy pins numpy < 2, which vdanim's own venv does not use. Elsewhere those tests skip.
BVENV  := .venv-blender
BLSTAMP := $(BVENV)/.installed
$(BLSTAMP):
	@if python3 -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then \
	  python3 -m venv $(BVENV) && $(BVENV)/bin/python -m pip install -q 'bpy==4.5.*' \
	  && touch $@; \
	else echo "Blender's bpy needs Python 3.11 (this is $$(python3 -V)): its tests will skip"; fi
blender-venv: $(BLSTAMP)

# Debian's chromium for the browser tests (Playwright drives it; no browser download)
chromium:
	@bash scripts/install-chromium.sh

test: lint web-test blender-venv chromium
	VDANIM_BLENDER_PYTHON=$$( [ -f $(BLSTAMP) ] && echo $(CURDIR)/$(BVENV)/bin/python ) \
	  $(PY) -m pytest -q

bench: $(BSTAMP)
	$(PY) bench/run.py

clean:
	rm -rf $(VENV) $(BVENV) build *.egg-info src/*.egg-info web/node_modules web/*/dist src/vdanim/editor/static
