# hyvol: `make demo` and `make test` set everything up from nothing and are cheap to repeat.
PYTHON    ?= python3.11
# Blender 5.1 and later run Python 3.13. Under pyenv its shim needs the version named.
PYTHON313 ?= env PYENV_VERSION=3.13.0 python3.13
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip --disable-pip-version-check
# One environment per Blender line the add-on is tested on; .venv is the main one (4.5).
VENV52 := .venv-blender-5.2
VENV42 := .venv-blender-4.2
ENGINE_SOURCES := $(shell find native -path native/build -prune -o -type f \( -name '*.py' -o -name '*.cpp' -o -name '*.h' -o -name '*.cu' -o -name '*.cuh' -o -name 'CMakeLists.txt' -o -name 'pyproject.toml' \) -print)
NO_TESTS = rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests ran" >&2; exit 1; fi; [ $$rc -eq 0 ] || exit $$rc

.PHONY: setup setup-blender demo test extension bench clean

setup: $(VENV)/.engine-stamp

# The Blender lines beside the main one: 5.2 (Python 3.13, numpy 2) and 4.2 (Python 3.11).
setup-blender: $(VENV52)/.engine-stamp $(VENV42)/.deps-stamp

$(VENV)/.deps-stamp: requirements/blender-4.5.txt requirements/common.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q -r requirements/blender-4.5.txt
	@touch $@

# The engine is built from source without build isolation, so a rebuild after a change is
# an incremental ninja build in native/build/ and needs no network.
$(VENV)/.engine-stamp: $(VENV)/.deps-stamp $(ENGINE_SOURCES)
	$(PIP) install -q --no-build-isolation --no-deps ./native
	@touch $@

$(VENV52)/.deps-stamp: requirements/blender-5.2.txt requirements/common.txt
	@test -x $(VENV52)/bin/python || { \
	  $(PYTHON313) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 13))' 2>/dev/null || { \
	    echo "make: Blender 5.1 and later need Python 3.13, and '$(PYTHON313)' is not it: install 3.13 or set PYTHON313=/path/to/python3.13" >&2; exit 1; }; \
	  $(PYTHON313) -m venv $(VENV52); }
	$(VENV52)/bin/python -m pip --disable-pip-version-check install -q -r requirements/blender-5.2.txt
	@touch $@

# The cp313 engine, the one Blender 5.1+ loads, tested under numpy 2.
$(VENV52)/.engine-stamp: $(VENV52)/.deps-stamp $(ENGINE_SOURCES)
	$(VENV52)/bin/python -m pip --disable-pip-version-check install -q --no-build-isolation --no-deps ./native
	@touch $@

$(VENV42)/.deps-stamp: requirements/blender-4.2.txt
	@test -x $(VENV42)/bin/python || $(PYTHON) -m venv $(VENV42)
	$(VENV42)/bin/python -m pip --disable-pip-version-check install -q -r requirements/blender-4.2.txt
	@touch $@

demo: setup
	$(PY) -m hyvol.demo
	$(PY) examples/nbody_scene.py -- --out build/demo/nbody_blender.png

# Engine tests on Python 3.11 (numpy 1.26) and 3.13 (numpy 2); the add-on tests install
# the extension zip into Blender 4.2, 4.5 and 5.2 (HYVOL_BLENDER_LINES makes a missing one fail).
test: setup setup-blender
	HYVOL_BLENDER_LINES="4.2 4.5 5.2" $(PY) -m pytest -q tests; $(NO_TESTS)
	$(VENV52)/bin/python -m pytest -q tests --ignore=tests/addon; $(NO_TESTS)

# The extension zip (add-on + engine wheels for Python 3.11 and 3.13 + Warp), built and
# validated with Blender's own builder.
extension: setup $(VENV52)/.deps-stamp
	$(PY) tools/build_extension.py --python313 $(VENV52)/bin/python

bench: setup
	$(PY) -m hyvol bench cpu

clean:
	rm -rf $(VENV) $(VENV52) $(VENV42) native/build dist
