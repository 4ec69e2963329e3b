# The README's commands. Each target sets up what it needs by itself:
# system packages (tools/system_deps.sh), a virtual environment in .venv,
# and the package built from source with pip.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
BUILD := build
CMAKE_GEN := -G Ninja

.PHONY: demo test interop package docs docs-html bench sanitize fuzz system venv install cpp consumer clean
.PHONY: wheel

demo: install
	$(PY) -m gplvm_ik demo --out out --gltf

# The C++ tests build in the Python module's CMake tree (build/python), so
# the core compiles once; pytest runs on PYTEST_WORKERS processes (a file's
# tests stay together, sharing its fitted models) and lists its slowest.
PYTEST_WORKERS ?= 2
test: INSTALL_DEFINES += -Ccmake.define.GPLVM_IK_BUILD_TESTS=ON
test: install consumer docs-html
	bash tools/system_deps.sh --browser
	bash tools/system_deps.sh --blender-python
	bash tools/node_deps.sh
	$(PY) -m ruff check python tests bench examples tools docs
	$(PY) -m mypy
	cd $(BUILD)/python && ctest --output-on-failure -j2
	GPLVM_IK_CONSUMER=$(abspath $(BUILD)/consumer/gplvm_ik_consumer) GPLVM_IK_DOCS_HTML=$(abspath $(DOCS_HTML)) \
	  $(PY) -m pytest -n $(PYTEST_WORKERS) --dist loadfile --durations=10 tests/python

# Our BVH and glTF exports against Blender's own importers (installs Debian's blender).
interop: install
	bash tools/system_deps.sh --blender
	$(PY) -m pytest tests/python/test_interop_blender.py -ra

# The documentation site (docs/, Sphinx) with warnings as errors and every
# reference resolved, then its test: every public name documented, no broken
# link, and the pages in headless Chromium (equations rendered, no network).
DOCS_HTML := $(BUILD)/docs/html
docs-html: install
	$(PY) -m sphinx -W --keep-going -n -q -b html docs $(DOCS_HTML)

docs: docs-html
	bash tools/system_deps.sh --browser
	GPLVM_IK_DOCS_HTML=$(abspath $(DOCS_HTML)) $(PY) -m pytest tests/python/test_docs.py -ra

# The package as users and packagers build it (slow: one more build of the
# core, make wheel's): python -m build makes the sdist and, from it, the
# wheel, in pip's isolation, from a clean copy of the tracked files; the
# wheel is installed into a new venv with its runtime dependencies only, and
# fits and solves.
package: wheel
	GPLVM_IK_DIST=$(abspath dist) $(PY) -m pytest tests/package/test_package.py -ra

# The wheel for machines without the system libraries, into dist/ with the
# sdist (tools/build_wheel.py): that build's wheel repaired by auditwheel,
# NLopt, OpenBLAS and their Fortran runtime copied in, tagged manylinux;
# then alone in a new venv it must fit and solve on the libraries it carries.
wheel: venv
	$(PY) -m pip install -q auditwheel patchelf
	$(PY) tools/build_wheel.py dist
	GPLVM_IK_DIST=$(abspath dist) $(PY) -m pytest tests/package/test_wheel.py -ra

bench: install
	bash tools/system_deps.sh --bench
	$(PY) -m pip install -q GPy pin || echo "GPy/pin unavailable: benchmarks run without them"
	cmake -S . -B $(BUILD)/bench $(CMAKE_GEN) -DCMAKE_BUILD_TYPE=Release -DGPLVM_IK_BUILD_TESTS=OFF \
	  -DGPLVM_IK_BUILD_BENCH=ON
	cmake --build $(BUILD)/bench -j2
	$(PY) bench/bench_objective.py
	$(PY) bench/bench_kinematics.py --cpp-bench $(BUILD)/bench/bench/gplvm_ik_bench_cpp
	$(PY) bench/bench_ik.py
	$(PY) bench/bench_fit.py
	$(PY) bench/bench_sparse.py
	$(PY) bench/bench_goals.py
	$(PY) bench/bench_reach.py
	$(PY) bench/bench_hier.py
	$(PY) bench/bench_root.py
	$(PY) bench/bench_streams.py
	$(PY) bench/bench_plant.py
	bash tools/system_deps.sh --browser
	$(PY) bench/bench_pose.py
	$(PY) bench/bench_select.py

# The C++ library, its tests and the C++ host under ASan + UBSan, the host's
# threads under TSan, and a 60 s fuzz run per file reader (tools/sanitize.sh).
sanitize: install fuzz
	bash tools/sanitize.sh

# The libFuzzer targets (clang) and atheris for the BVH reader; run by
# `make sanitize`, or by hand: build/fuzz/tests/fuzz/fuzz_model_file CORPUS.
fuzz: install
	bash tools/system_deps.sh --fuzz
	$(PY) -m pip install -q atheris || echo "atheris unavailable: the BVH fuzz target is skipped"
	CXX=clang++ cmake -S . -B $(BUILD)/fuzz $(CMAKE_GEN) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGPLVM_IK_BUILD_TESTS=OFF \
	  -DGPLVM_IK_BUILD_FUZZ=ON -DGPLVM_IK_SANITIZE=address,undefined,fuzzer-no-link
	cmake --build $(BUILD)/fuzz -j2

system:
	bash tools/system_deps.sh

$(VENV)/.deps: pyproject.toml Makefile | system
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "scikit-build-core>=0.10" "pybind11>=2.12" "pybind11-stubgen>=2.5" numpy scipy pytest \
	  "pytest-xdist>=3" matplotlib \
	  "pygltflib>=1.16" ruff mypy "dask[distributed]" build \
	  "sphinx>=7" furo "myst-parser>=2" "sphinx-argparse>=0.4" sphinx-mathjax-offline
	# gplvm_ik[pose]: the posing server (gplvm-ik pose) and its browser tests.
	$(PY) -m pip install -q "aiohttp>=3.9"
	touch $@

venv: $(VENV)/.deps

# Incremental: scikit-build-core keeps its CMake tree in build/python
# (make test adds the C++ tests to it through INSTALL_DEFINES). Warnings
# are errors in this tree whatever the target, so that going from one
# target to another reconfigures without recompiling the core.
INSTALL_DEFINES = -Ccmake.define.GPLVM_IK_WARNINGS_AS_ERRORS=ON
install: venv
	$(PY) -m pip install -q --no-build-isolation --no-deps -Cbuild-dir=$(BUILD)/python $(INSTALL_DEFINES) .

cpp: system
	cmake -S . -B $(BUILD)/cpp $(CMAKE_GEN) -DCMAKE_BUILD_TYPE=Release \
	  -DGPLVM_IK_BUILD_TESTS=ON -DGPLVM_IK_WARNINGS_AS_ERRORS=ON
	cmake --build $(BUILD)/cpp -j2

# A stand-alone C++ host built against a fresh install of the library (the
# one the Python module's tree built: the same sources and flags).
consumer: install
	rm -rf $(BUILD)/install
	cmake --install $(BUILD)/python --prefix $(abspath $(BUILD)/install) --component cpp
	cmake -S tests/consumer -B $(BUILD)/consumer $(CMAKE_GEN) -DCMAKE_BUILD_TYPE=Release \
	  -DCMAKE_PREFIX_PATH=$(abspath $(BUILD)/install)
	cmake --build $(BUILD)/consumer

clean:
	rm -rf $(BUILD) out
