# imuvib — the two commands of the quick start are `make book` and `make test`.
SHELL := /bin/bash
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
JB_FLAGS := -W -n --keep-going

.PHONY: install book test unit notebooks bench clean data

# Create the venv if missing and install the pinned requirements plus imuvib (editable). Re-runs when the pins change.
$(STAMP): requirements.txt pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -r requirements.txt
	$(BIN)/python -m pip install -q --no-deps --no-build-isolation -e .
	touch $(STAMP)

install: $(STAMP)

# Execute every notebook on the bundled data and render the static HTML book to _build/html/.
book: install
	$(BIN)/jupyter-book build . $(JB_FLAGS) || { cat _build/html/reports/*.log 2>/dev/null; exit 1; }
	@test -f _build/html/index.html && echo "book: _build/html/index.html"

# Unit tests, every notebook under pytest (nbmake), then the book build.
test: install
	$(BIN)/pytest tests
	$(BIN)/pytest --nbmake --nbmake-timeout=900 notebooks
	$(MAKE) book

unit: install
	$(BIN)/pytest tests

notebooks: install
	$(BIN)/pytest --nbmake --nbmake-timeout=900 notebooks

bench: install
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

data: install
	$(BIN)/python -m imuvib.simulate --all --out data/cache/export

clean:
	rm -rf _build
