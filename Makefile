# The two commands a newcomer needs: `make demo` and `make test`. Both set up .venv first.
VENV   ?= .venv
PYTHON ?= python3
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml deploy/debian-packages.txt | cksum | cut -d' ' -f1)

.PHONY: setup demo test bench clean

$(STAMP): pyproject.toml deploy/debian-packages.txt
	@bash deploy/install-system-packages.sh
	@$(PY) -m pip --version >/dev/null 2>&1 || { rm -rf $(VENV); $(PYTHON) -m venv $(VENV); }
	@$(PY) -m pip install --quiet --disable-pip-version-check --upgrade pip
	@$(PY) -m pip install --quiet --disable-pip-version-check -e ".[test,bench]"
	@rm -f $(VENV)/.installed-* && touch $@

setup: $(STAMP)

demo: setup
	@$(VENV)/bin/brian demo

test: setup
	@$(PY) -m pytest

bench: setup
	@for b in bus deliberation learning vision speech physio actuation; do $(PY) -m benchmarks.$$b; done

clean:
	rm -rf $(VENV) .pytest_cache
