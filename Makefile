# geosense: two set-up commands, `make demo` and `make test`; everything else is for developers.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEMO_DIR ?= demo-output

.PHONY: demo test test-fast bench lint sysdeps clean architecture lock

# System packages the simulator (fonts) and the Tesseract OCR engine need. Installed with apt when
# we are root and they are missing; elsewhere a one-line hint (geosense then reports what is absent).
sysdeps:
	@bash .ci/sysdeps.sh

$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[dev]'
	@touch $(STAMP)

# Re-pin constraints.txt to the newest versions pyproject.toml allows (a fresh venv beside this one).
lock:
	rm -rf .venv-lock && $(PYTHON) -m venv .venv-lock
	.venv-lock/bin/python -m pip install -q --upgrade pip
	.venv-lock/bin/python -m pip install -q -e '.[dev]'
	{ sed -n '1,3p' constraints.txt; .venv-lock/bin/python -m pip freeze --exclude-editable | grep -v '^#'; } > constraints.txt.tmp
	mv constraints.txt.tmp constraints.txt && rm -rf .venv-lock

demo: sysdeps $(STAMP)
	$(VENV)/bin/geosense demo -o $(DEMO_DIR)

# The whole suite; tests that need ../shared/data skip with a reason when it is absent.
test: sysdeps $(STAMP)
	$(PY) -m pytest

test-fast: $(STAMP)
	$(PY) -m pytest -m "not slow"

bench: sysdeps $(STAMP)
	@set -e; for f in benchmarks/bench_*.py; do echo "== $$f"; $(PY) $$f; done

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check src tests benchmarks tools

# Redraw docs/architecture.png from the code's imports (and list any import against the rules).
architecture: $(STAMP)
	$(PY) tools/import_graph.py --png docs/architecture.png

clean:
	rm -rf $(VENV) $(DEMO_DIR) .pytest_cache
