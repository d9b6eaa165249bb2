# The two set-up commands: `make demo` (the paper's study, end to end) and `make test`.
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=
RESULTS ?= results
# New build trees use Ninja (scripts/install-deps.sh installs it): unlike Make's per-target
# order, it compiles a target's files while the libraries it links are still being built.
# CMake reads this only when it creates a tree; an existing one keeps its generator.
export CMAKE_GENERATOR ?= Ninja

.PHONY: all deps deps-demo deps-lint build configure test demo bench lint lint-format lint-tidy clean

all: build

deps:
	@scripts/install-deps.sh build

deps-demo:
	@scripts/install-deps.sh demo

deps-lint:
	@scripts/install-deps.sh lint

build: deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j$(JOBS)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j$(JOBS)

# The paper's reproduction (9 s), then the whole-body study with one seed, learned model and
# oracle (together 1 min 40 s measured on 2 busy cores, docs/wholebody.md: under the two
# minutes); the study's five seeds take about 9 min.
demo: deps-demo build
	$(BUILD)/cml reproduce --out $(RESULTS) --force
	$(BUILD)/cml study wholebody --out $(RESULTS)/wholebody --seeds 1 --force
	@echo "The whole-body study over 5 seeds (about 9 min): $(BUILD)/cml study wholebody --out $(RESULTS)/wholebody --seeds 5 --force"

bench: build
	$(BUILD)/bench/bench_fit

# Developer extra, not a set-up command: formatting and clang-tidy over the whole tree
# (docs/hardening.md, "Format and lint"). clang-tidy needs only a configured build tree.
configure: deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)

lint: deps-lint configure
	scripts/lint.sh --build $(BUILD) --jobs $(JOBS)

lint-format: deps-lint
	scripts/lint.sh --format

lint-tidy: deps-lint configure
	scripts/lint.sh --tidy --build $(BUILD) --jobs $(JOBS)

clean:
	rm -rf $(BUILD)
