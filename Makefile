# hyvol: `make demo` and `make test` set everything up from nothing and are cheap to repeat.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip --disable-pip-version-check
ENGINE_SOURCES := $(shell find native -path native/build -prune -o -type f \( -name '*.py' -o -name '*.cpp' -o -name '*.h' -o -name '*.cu' -o -name '*.cuh' -o -name 'CMakeLists.txt' -o -name 'pyproject.toml' \) -print)

.PHONY: setup demo test extension bench clean

setup: $(VENV)/.engine-stamp

$(VENV)/.deps-stamp: requirements.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q -r requirements.txt
	@touch $@

# The engine is built from source without build isolation, so a rebuild after a change is
# an incremental ninja build in native/build/ and needs no network.
$(VENV)/.engine-stamp: $(VENV)/.deps-stamp $(ENGINE_SOURCES)
	$(PIP) install -q --no-build-isolation --no-deps ./native
	@touch $@

demo: setup
	$(PY) -m hyvol.demo
	$(PY) examples/nbody_scene.py -- --out build/demo/nbody_blender.png

test: setup
	$(PY) -m pytest -q tests; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests ran" >&2; exit 1; fi; exit $$rc

# The extension zip (wheels + add-on) is built and validated with Blender's own builder.
extension: setup
	$(PY) tools/build_extension.py

bench: setup
	$(PY) -m hyvol bench cpu

clean:
	rm -rf $(VENV) native/build dist
