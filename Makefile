# Two commands: `make demo` and `make test`. Each sets up .venv when missing or stale.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PIP_FLAGS ?=

.PHONY: demo test lint typecheck pytest setup browser clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

# torch is pinned to the CPU build through constraints.txt (see README, "GPU").
$(STAMP): pyproject.toml constraints.txt | $(BIN)/python
	$(BIN)/pip install $(PIP_FLAGS) -c constraints.txt -e '.[dev]'
	touch $(STAMP)

# ./seek: a shim to .venv's `seek`, so the README's commands work without activating
# .venv (`./seek plan ...`; or `. .venv/bin/activate` and then plain `seek`).
seek: $(STAMP)
	@printf '#!/bin/sh\n# made by make: runs the seek command of this checkout'"'"'s .venv\nexec "$$(dirname "$$0")/$(BIN)/seek" "$$@"\n' > seek
	@chmod +x seek
	@echo "made ./seek (runs $(BIN)/seek); or activate the venv: . $(BIN)/activate"

setup: $(STAMP) seek

# Debian's Chromium for the console's browser tests (playwright's own download fails offline).
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  echo "installing Debian chromium for the browser tests"; \
	  (apt-get update -q && apt-get install -y -q chromium chromium-driver) >/dev/null \
	  || sudo sh -c 'apt-get update -q && apt-get install -y -q chromium chromium-driver'; }

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(STAMP)
	$(BIN)/mypy mission

pytest: $(STAMP) browser
	$(BIN)/pytest -q -n 2 --timeout 600

test: lint typecheck pytest seek

demo: $(STAMP) seek
	$(BIN)/seek demo

clean:
	rm -rf $(VENV) build *.egg-info seek
