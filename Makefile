# Two entry points: `make demo` and `make test`. Each creates .venv and installs what it needs.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TF2_MSGS := $(VENV)/share/tf2_msgs/omniform_build.json
TF2_BUILD := src/omniform/deploy/ros2/tf2_msgs_build.py

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade "pip==26.3"
	$(BIN)/python -m pip install -q -e ".[test,ros2,envs,live]"
	touch $(STAMP)

# tf2_msgs (the /tf message type; no PyPI wheel) generated and compiled into .venv from the ROS
# wheels' rosidl generators; gcc, g++ and the Python headers are installed only when missing
BUILD_PACKAGES := gcc g++ python3-dev
$(TF2_MSGS): $(STAMP) $(TF2_BUILD)
	@$(BIN)/python -m omniform.deploy.ros2.tf2_msgs_build --check-tools 2>/dev/null || \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
	    $(BUILD_PACKAGES) >/dev/null; } || echo "warning: could not install $(BUILD_PACKAGES)"
	$(BIN)/python -m omniform.deploy.ros2.tf2_msgs_build

.PHONY: setup gl demo test lint bench tf2-msgs
setup: $(TF2_MSGS) gl
tf2-msgs: $(TF2_MSGS)

# offscreen OpenGL (EGL, Mesa) for MuJoCo's renderer; installed only when missing
GL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0
gl:
	@ldconfig -p | grep -q libEGL_mesa.so.0 && ldconfig -p | grep -q libOpenGL.so.0 || \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
	    $(GL_PACKAGES) >/dev/null; } || echo "warning: could not install $(GL_PACKAGES); MuJoCo rendering is off"

demo: $(TF2_MSGS)
	MPLBACKEND=Agg $(BIN)/omniform run thesis-numerical --out results/thesis-numerical

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/mypy src

# one worker per core, a test file per worker (module fixtures such as a recorded ROS run are shared)
# the kernels compiled first, each family once and the families in parallel (omniform warmup),
# so the test workers do not compile the same kernels side by side
test: $(TF2_MSGS) gl lint
	$(BIN)/omniform warmup
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n auto --dist loadfile

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_reactive.py
