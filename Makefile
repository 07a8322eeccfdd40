# The two entry points of the README: `make reproduce` and `make test`.
# Each bootstraps what it needs: a virtual environment with the Python packages.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.shh-installed
LMAX ?= 8

.PHONY: reproduce test test-exhaustive generate scene-reference opcount audit interpolation-order stability scenes paper-table estimators viewer bench clean

# Debian packages the tests use: g++ and cmake (C++ backend, its CMake package), glslang-tools
# (GLSL validation, HLSL to SPIR-V), EGL + Mesa llvmpipe (headless GLSL execution), Mesa lavapipe
# + the Vulkan loader (HLSL compute shaders run as SPIR-V), libglm-dev (the GLM drop-in overload).
DEBIAN_PACKAGES := g++ cmake glslang-tools libegl1 libegl-mesa0 libgl1-mesa-dri libglm-dev mesa-vulkan-drivers libvulkan-dev \
	chromium chromium-driver
# (first: the install compiles C++)
DEBIAN_STAMP := build/.shh-debian

$(DEBIAN_STAMP):
	@if ! dpkg -s $(DEBIAN_PACKAGES) >/dev/null 2>&1; then \
		echo "installing Debian packages: $(DEBIAN_PACKAGES)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(DEBIAN_PACKAGES); \
	fi
	mkdir -p $(dir $@) && touch $@

# pyproject.toml's build requirements, one per line (tomllib from Python 3.11, pip's own tomli before)
BUILD_REQUIREMENTS := import sys; toml = __import__("tomllib") if sys.version_info >= (3, 11) else __import__("pip._vendor.tomli", fromlist=["load"]); print(chr(10).join(toml.load(open("pyproject.toml", "rb"))["build-system"]["requires"]))

# pip install builds the extension shh_native from generated/native and the generated/cpp headers
# (setup.py): reinstall when they change. The build requirements (pyproject.toml) go into the venv
# itself and the build uses them there (--no-build-isolation): no second environment to fill, and
# tests/test_wheel.py's wheel build finds the binding in the compile cache. The kernel libraries
# compile into the compile cache while pip fetches and installs the dependencies (_native_build.py
# needs nothing but Python); pip's build then finds them there, or waits on the ones in progress.
$(STAMP): pyproject.toml setup.py $(wildcard generated/native/*) $(wildcard generated/cpp/*.hpp) generated/python/shh_kernels/_native_build.py | $(DEBIAN_STAMP)
	$(PYTHON) -m venv $(VENV) || (apt-get update && apt-get install -y python3-venv && $(PYTHON) -m venv $(VENV))
	$(PYTHON) generated/python/shh_kernels/_native_build.py & ahead=$$!; \
	$(BIN)/pip install -q --upgrade pip && \
	$(BIN)/python -c '$(BUILD_REQUIREMENTS)' | xargs -d '\n' $(BIN)/pip install -q && \
	$(BIN)/pip install -q --no-build-isolation -e '.[test]'; status=$$?; wait $$ahead; exit $$status
	touch $@

## regenerate everything committed under generated/ and paper_checks/
reproduce: generate scene-reference opcount audit interpolation-order stability scenes paper-table estimators viewer bench

# `shh generate` replaces generated/ as a whole, atomically (nothing stale survives)
generate: $(STAMP)
	$(BIN)/shh generate --methods ssh,scd,closed_form --out generated

## the key tables of the scene file reference, rendered from the scene model
scene-reference: $(STAMP)
	$(BIN)/shh scene-reference

opcount: $(STAMP)
	$(BIN)/shh opcount --from generated --format md --out paper_checks/opcount_table.md --plot paper_checks/fig2_opcount
	$(BIN)/shh opcount --from generated --format json --out paper_checks/opcount.json

audit: $(STAMP)
	$(BIN)/shh audit --lmax $(LMAX) --format md --out paper_checks/audit.md
	$(BIN)/shh audit --lmax $(LMAX) --format json --out paper_checks/audit.json

## the order of accuracy of the grid's interpolation schemes on a smooth lighting field (log-log plot)
interpolation-order: $(STAMP)
	$(BIN)/shh interpolation-order --out paper_checks/interpolation_order.md --plot paper_checks/interpolation_order

## what keeps a grid bounded near small lights: guard shells and slope limiter one at a time (near_lights),
## then the method on every packaged scene
stability: $(STAMP)
	$(BIN)/shh stability near_lights --quiet --out paper_checks/stability.md --json paper_checks/stability.json

## the example scenes: uniform vs adaptive lighting grid at equal construction time (uniform depths d-3..d+1,
## down to where errors are visible), every error metric at equal vertex count, with images
SCENES := default few_large_lights many_small_lights close_light paper_scale near_lights
scenes: $(STAMP)
	rm -rf paper_checks/scenes
	$(BIN)/shh scene $(SCENES) --compare --sweep=-3,-2,-1,1 --metrics --images paper_checks/scenes --image-link scenes \
		--out paper_checks/scenes.md --json paper_checks/scenes.json

## the paper's results table on the four paper-class scenes (the paper's regime: paper_regime_object, paper_regime_room;
## lights near the surfaces: paper_object, paper_room): adaptive, dense and occupancy grids at finest levels 3-6, side
## by side with the paper's figures, with images and the PSNR-Tg plot
paper-table: $(STAMP)
	rm -rf paper_checks/paper_table
	$(BIN)/shh paper-table paper_regime_object paper_regime_room paper_object paper_room --quiet --images paper_checks/paper_table \
		--out paper_checks/paper_table.md --json paper_checks/paper_table.json

## which error estimate places the adaptive grid's vertices best: every metric (the oracle included) and rule, at
## equal vertices and equal time, on the four paper-class scenes and near_lights (images 512 pixels wide)
estimators: $(STAMP)
	rm -rf paper_checks/estimators
	$(BIN)/shh estimators --quiet --images paper_checks/estimators \
		--out paper_checks/estimators.md --json paper_checks/estimators.json

## the viewer's frame time on the two paper-class scenes in headless Chromium, and its screenshots
VIEW_PAGES := build/view
viewer: $(STAMP) $(DEBIAN_STAMP)
	rm -rf $(VIEW_PAGES) paper_checks/viewer
	$(BIN)/shh view paper_object --grid adaptive --quiet --out $(VIEW_PAGES)/paper_object
	$(BIN)/shh view paper_room --grid adaptive --quiet --out $(VIEW_PAGES)/paper_room
	$(BIN)/shh view-timing $(VIEW_PAGES)/paper_object $(VIEW_PAGES)/paper_room --frames 3 --images paper_checks/viewer \
		--out paper_checks/viewer.md --json paper_checks/viewer.json

## accuracy vs time of every method and peer, one run (one thread; about 30 minutes, half of it compiling)
bench: $(STAMP) $(DEBIAN_STAMP)
	$(BIN)/shh bench --bands 2,4,8,16 --format md --out paper_checks/bench.md --json paper_checks/bench.json \
		--plot paper_checks/bench_pareto

## the test suite; exhaustive checks run at a smaller bound (SHH_EXHAUSTIVE_LMAX). Test files run
## in parallel, one worker per core (pytest-xdist; a file stays in one worker, so its fixtures are built once)
PYTEST := $(BIN)/python -m pytest -q -n auto --dist loadfile --durations=25
test: $(STAMP) $(DEBIAN_STAMP)
	SHH_EXHAUSTIVE_LMAX=$${SHH_EXHAUSTIVE_LMAX:-6} $(PYTEST)

## the exhaustive checks at the full bound
test-exhaustive: $(STAMP) $(DEBIAN_STAMP)
	SHH_EXHAUSTIVE_LMAX=10 $(PYTEST) -m exhaustive

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache
