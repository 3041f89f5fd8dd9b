# urbanlabel: `make demo` and `make test` work on a fresh Debian 12 machine (they install what
# is missing first). Build folders: build/release (CLI, benchmarks, demo), build/test (the same
# code with assertions on, plus the tests).
SHELL := /bin/bash
JOBS ?= $(shell nproc)
CI ?= false
WERROR := $(if $(filter true,$(CI)),ON,OFF)

# Exactly the Debian packages the build, the tests and the demo need. OpenBLAS is here on
# purpose: Debian's FAISS otherwise runs on the slow reference BLAS.
DEB_PACKAGES := g++ make cmake libeigen3-dev libopencv-dev libopencv-contrib-dev libembree-dev \
  libtbb-dev libfaiss-dev libopenblas-dev libhwy-dev nlohmann-json3-dev libcli11-dev \
  libgtest-dev libgmock-dev libbenchmark-dev libdeflate-dev

RELEASE_DIR := build/release
TEST_DIR := build/test
CLI := $(RELEASE_DIR)/apps/urbanlabel
DEMO_DIR ?= build/demo

.PHONY: deps build build-test test demo bench fuzz clean

deps:
	@missing=""; for p in $(DEB_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -z "$$missing" ]; then echo "deps: all $(words $(DEB_PACKAGES)) Debian packages present"; \
	else echo "deps: installing$$missing"; \
	  SUDO=$$([ "$$(id -u)" = 0 ] || echo sudo); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi

build: deps
	cmake -S . -B $(RELEASE_DIR) -DCMAKE_BUILD_TYPE=Release -DUL_WERROR=$(WERROR) > /dev/null
	cmake --build $(RELEASE_DIR) -j $(JOBS)

build-test: deps
	cmake -S . -B $(TEST_DIR) -DCMAKE_BUILD_TYPE=Release -DUL_ASSERTIONS=ON -DUL_WERROR=$(WERROR) > /dev/null
	cmake --build $(TEST_DIR) -j $(JOBS)

test: build-test
	cd $(TEST_DIR) && CI=$(CI) ctest -j $(JOBS) --output-on-failure --timeout 900

demo: build
	@./apps/demo.sh $(CLI) $(DEMO_DIR)

bench: build
	$(RELEASE_DIR)/bench/ul_bench --benchmark_min_time=0.2

# Coverage-guided fuzzing of the readers (tests/fuzz/README.md): needs clang, not part of `make test`.
FUZZ_SECONDS ?= 60
fuzz: build
	@dpkg-query -W -f='$${Status}' libclang-rt-14-dev 2>/dev/null | grep -q "install ok installed" && command -v clang++ > /dev/null || \
	  { SUDO=$$([ "$$(id -u)" = 0 ] || echo sudo); $$SUDO apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends clang libclang-rt-14-dev; }
	tests/fuzz/run.sh $(FUZZ_SECONDS)

clean:
	rm -rf build
