# The README's commands. Each installs missing Debian packages first
# (scripts/install-deps), then builds in $(BUILD) (Release).
BUILD ?= build
MPI_BUILD ?= $(BUILD)-mpi
SANITIZE_BUILD ?= $(BUILD)-sanitize
# Seconds each libFuzzer harness runs under make fuzz.
FUZZ_SECONDS ?= 60
# ccache (when the build finds it) keys on paths relative to the checkout, so clones
# and the two build folders share compiled objects.
export CCACHE_BASEDIR ?= $(CURDIR)
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all deps configure build demo test test-mpi mpi-tests test-sanitize sanitize-build fuzz bench install clean

all: build

deps:
	@scripts/install-deps

configure: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS) >/dev/null

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

# The distributed tests join in when OpenMPI and parallel HDF5 are installed
# (make test-mpi installs them first).
test: build
	@ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)
	@if [ ! -x /usr/bin/chromium ] && [ -z "$$APTK_CHROMIUM" ]; then echo "make test: Chromium is not installed, so the browser test of aptk view was skipped"; \
	elif [ ! -d tests/browser/node_modules/playwright-core ]; then echo "make test: playwright-core is not installed (Node.js 20 and npm needed), so the browser test of aptk view was skipped"; fi
	@if [ -z "$$(scripts/install-deps --mpi --print)" ]; then $(MAKE) --no-print-directory mpi-tests; \
	else echo "make test: OpenMPI is not installed, so the distributed tests were skipped (make test-mpi runs them)"; fi

test-mpi:
	@scripts/install-deps --mpi
	@$(MAKE) --no-print-directory mpi-tests

# A second build with -DAPTK_WITH_MPI=ON: the CLI and the MPI suites only.
mpi-tests:
	@cmake -S . -B $(MPI_BUILD) -DCMAKE_BUILD_TYPE=Release -DAPTK_WITH_MPI=ON -DAPTK_BUILD_BENCH=OFF $(CMAKE_FLAGS) >/dev/null
	@cmake --build $(MPI_BUILD) -j $(JOBS) --target aptk aptk_mpi_tests aptk_mpi_cli_tests
	@ctest --test-dir $(MPI_BUILD) -L mpi --output-on-failure -j $(JOBS)

# A third build with clang-16, AddressSanitizer, UndefinedBehaviorSanitizer and the
# libFuzzer harnesses: the suites (no Python module, no benchmarks) and a short fuzzing
# run of each harness from its corpus in tests/fuzz/corpus. Its objects carry line tables
# (-g), which ccache would key on the folder: CCACHE_NOHASHDIR lets clones share them.
sanitize-build:
	@scripts/install-deps --sanitize
	@cmake -S . -B $(SANITIZE_BUILD) -DCMAKE_BUILD_TYPE=Sanitize \
	  -DCMAKE_C_COMPILER=clang-16 -DCMAKE_CXX_COMPILER=clang++-16 \
	  -DCMAKE_C_FLAGS_SANITIZE="-O1 -gline-tables-only" -DCMAKE_CXX_FLAGS_SANITIZE="-O1 -gline-tables-only" \
	  -DAPTK_FUZZ=ON -DBUILD_SHARED_LIBS=OFF -DAPTK_BUILD_BENCH=OFF -DAPTK_BUILD_PYTHON=OFF $(CMAKE_FLAGS) >/dev/null
	@CCACHE_NOHASHDIR=1 cmake --build $(SANITIZE_BUILD) -j $(JOBS) $(if $(SANITIZE_TARGETS),--target $(SANITIZE_TARGETS),)

# SANITIZE_TARGETS limits what the sanitizer build compiles (empty: everything);
# SANITIZE_SUITES picks suites by label (aptk_core_tests, aptk_algorithms_tests,
# aptk_acquisition_tests, aptk_cli_tests, fuzz; ctest -L regex); empty runs them all.
SANITIZE_SUITES ?=
SANITIZE_TARGETS ?=
test-sanitize: sanitize-build
	@ASAN_OPTIONS=allocator_may_return_null=1 UBSAN_OPTIONS=print_stacktrace=1 \
	  ctest --test-dir $(SANITIZE_BUILD) --output-on-failure -j $(JOBS) $(if $(SANITIZE_SUITES),-L '$(SANITIZE_SUITES)',)

# Longer fuzzing (FUZZ_SECONDS per harness); new inputs are merged into the corpora.
fuzz: sanitize-build
	@scripts/run-fuzzers $(SANITIZE_BUILD) $(FUZZ_SECONDS)

demo: build
	@scripts/demo $(BUILD)/cli/aptk demo-output

bench: configure
	@scripts/install-deps --bench
	@cmake --build $(BUILD) -j $(JOBS)
	@scripts/run-bench $(BUILD)

install: build
	@cmake --install $(BUILD) $(if $(PREFIX),--prefix $(PREFIX),)

clean:
	@rm -rf $(BUILD) $(MPI_BUILD) $(SANITIZE_BUILD) demo-output
