# The two commands the README opens with. Both create .venv when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# MAVProxy is a test peer only, in a venv of its own: it pulls in opencv-python, which
# must not sit beside the opencv-python-headless that Corral uses.
MAVPROXY_VENV := .venv-mavproxy
MAVPROXY_STAMP := $(MAVPROXY_VENV)/.installed

.PHONY: demo test lint bench clean browser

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

# The web page's end-to-end tests drive Debian's Chromium (Playwright's own browser
# download cannot be fetched here): installed when missing and this is root with apt,
# otherwise a clear failure that names the packages. Never skipped.
CHROMIUM := /usr/bin/chromium
browser:
	@test -x $(CHROMIUM) || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing Debian's chromium and chromium-driver for the browser tests"; \
	    apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium chromium-driver; \
	  else \
	    echo "make test: the browser tests need Debian's packages chromium and chromium-driver" \
	         "($(CHROMIUM)); install them: sudo apt-get install chromium chromium-driver" >&2; \
	    exit 1; \
	  fi; }

test: $(STAMP) $(MAVPROXY_STAMP) browser
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/corral bench

clean:
	rm -rf $(VENV) $(MAVPROXY_VENV) build *.egg-info
