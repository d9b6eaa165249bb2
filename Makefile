# The two set-up commands: `make demo` (the paper's study, end to end) and `make test`.
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=
RESULTS ?= results

.PHONY: all deps deps-demo build test demo bench clean

all: build

deps:
	@scripts/install-deps.sh build

deps-demo:
	@scripts/install-deps.sh demo

build: deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j$(JOBS)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j$(JOBS)

demo: deps-demo build
	$(BUILD)/cml reproduce --out $(RESULTS) --force

bench: build
	$(BUILD)/bench/bench_fit

clean:
	rm -rf $(BUILD)
