# The two commands of the README: `make run` and `make test`. Both build .venv on their own.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

# Browser tests drive Debian's Chromium; `make test` installs it when it is missing.
CHROMIUM := /usr/bin/chromium
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: run demo test screenshots bench clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[test]'
	touch $(STAMP)

# the game: the web pages on http://127.0.0.1:8000 and the 3-D console on :8080 (SQLite in ./data/)
run: $(STAMP)
	$(BIN)/bindbot serve

# the headless demo: an e-puck finds a star behind a block; writes out/demo/run.png
demo: $(STAMP)
	$(BIN)/bindbot run --target 0.55 0.45 --obstacle 0.3 0.2 0.08 0.08 --seed 1 --out out/demo

$(CHROMIUM):
	$(SUDO) apt-get update -qq
	DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq chromium

# Two legs: everything but the timing-sensitive tests on $(TEST_WORKERS) processes (pytest-xdist;
# a file's tests stay on one process, so its module fixtures are built once), then the tests
# marked `serial` (frame gaps, frame rates, memory and latency bounds) alone. Both legs always
# run; the target fails if either does.
TEST_WORKERS ?= 2
test: $(STAMP) $(CHROMIUM)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile -m 'not serial'; parallel=$$?; \
	$(BIN)/python -m pytest -q -m serial; serial=$$?; \
	[ $$parallel = 0 ] && [ $$serial = 0 ]

# the README's screenshots (docs/screenshot-*.png), taken by the browser tests
screenshots: $(STAMP) $(CHROMIUM)
	BINDBOT_SCREENSHOTS=docs $(BIN)/python -m pytest -q tests/web/test_browser.py tests/web/test_child_page.py tests/web/test_therapist_page.py tests/web/test_console_v2.py tests/web/test_grasp_child.py tests/web/test_grasp_console.py

bench: $(STAMP)
	$(BIN)/bindbot bench --json

clean:
	rm -rf $(VENV) out .pytest_cache
