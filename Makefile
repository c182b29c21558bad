# The two commands the README opens with. Both create .venv when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# MAVProxy is a test peer only, in a venv of its own: it pulls in opencv-python, which
# must not sit beside the opencv-python-headless that Corral uses.
MAVPROXY_VENV := .venv-mavproxy
MAVPROXY_STAMP := $(MAVPROXY_VENV)/.installed

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

$(MAVPROXY_STAMP):
	test -x $(MAVPROXY_VENV)/bin/python || $(PYTHON) -m venv $(MAVPROXY_VENV)
	$(MAVPROXY_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(MAVPROXY_VENV)/bin/python -m pip install --quiet 'MAVProxy>=1.8.70,<2'
	touch $(MAVPROXY_STAMP)

demo: $(STAMP)
	$(BIN)/corral demo

test: $(STAMP) $(MAVPROXY_STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/corral bench

clean:
	rm -rf $(VENV) $(MAVPROXY_VENV) build *.egg-info
