# The README's commands. Each installs missing Debian packages first
# (scripts/install-deps), then builds in $(BUILD) (Release).
BUILD ?= build
MPI_BUILD ?= $(BUILD)-mpi
# ccache (when the build finds it) keys on paths relative to the checkout, so clones
# and the two build folders share compiled objects.
export CCACHE_BASEDIR ?= $(CURDIR)
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all deps configure build demo test test-mpi mpi-tests bench install clean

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

demo: build
	@scripts/demo $(BUILD)/cli/aptk demo-output

bench: configure
	@scripts/install-deps --bench
	@cmake --build $(BUILD) -j $(JOBS)
	@scripts/run-bench $(BUILD)

install: build
	@cmake --install $(BUILD) $(if $(PREFIX),--prefix $(PREFIX),)

clean:
	@rm -rf $(BUILD) $(MPI_BUILD) demo-output
