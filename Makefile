# Two entry points: `make demo` and `make test`. Each creates .venv and installs what it needs.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade "pip==26.3"
	$(BIN)/python -m pip install -q -e ".[test,ros2]"
	touch $(STAMP)

.PHONY: setup gl demo test lint bench
setup: $(STAMP) gl

# offscreen OpenGL (EGL, Mesa) for MuJoCo's renderer; installed only when missing
GL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0
gl:
	@ldconfig -p | grep -q libEGL_mesa.so.0 && ldconfig -p | grep -q libOpenGL.so.0 || \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
	    $(GL_PACKAGES) >/dev/null; } || echo "warning: could not install $(GL_PACKAGES); MuJoCo rendering is off"

demo: $(STAMP)
	MPLBACKEND=Agg $(BIN)/omniform run thesis-numerical --out results/thesis-numerical

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy src

test: $(STAMP) gl lint
	MPLBACKEND=Agg $(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_reactive.py
