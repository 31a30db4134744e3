# Thin wrapper around CMake. `make demo` and `make test` install missing Debian packages first.
BUILD ?= build
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
CMAKE_FLAGS ?=

.PHONY: all deps configure build test test-all test-asan fuzz demo bench clean format format-check

all: build

deps:
	@bash scripts/install-deps.sh

configure: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS) > /dev/null

build: configure
	@cmake --build $(BUILD) -j$(JOBS)

# The default suite: everything except tests tagged [slow].
test: build
	@cd $(BUILD) && ctest --output-on-failure -j$(JOBS) -LE slow

test-all: build
	@cd $(BUILD) && ctest --output-on-failure -j$(JOBS)

# The default suite built with AddressSanitizer and UndefinedBehaviorSanitizer (any report fails
# the test that triggers it), in its own build folder.
SANITIZE = -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
test-asan: deps
	@cmake -S . -B $(BUILD)-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS="$(SANITIZE)" \
	  -DCMAKE_EXE_LINKER_FLAGS="$(SANITIZE)" -DCMAKE_SHARED_LINKER_FLAGS="$(SANITIZE)" > /dev/null
	@cmake --build $(BUILD)-asan -j$(JOBS)
	@cd $(BUILD)-asan && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
	  LSAN_OPTIONS=suppressions=$(CURDIR)/tests/lsan.supp:print_suppressions=0 \
	  ctest --output-on-failure -j$(JOBS) -LE slow

# libFuzzer (clang 14) on every parser, FUZZ_SECONDS each (scripts/fuzz.sh; FUZZ_JOBS at once).
FUZZ_SECONDS ?= 60
fuzz:
	@bash scripts/fuzz.sh $(BUILD)-fuzz $(FUZZ_SECONDS) $(FUZZ_TARGETS)

demo: build
	@bash scripts/demo.sh $(BUILD)/bin

# Benchmarks are built with -march=native in their own build folder.
bench: deps
	@cmake -S . -B $(BUILD)-native -DCMAKE_BUILD_TYPE=Release -DSD_NATIVE=ON -DSD_BUILD_TESTS=OFF > /dev/null
	@cmake --build $(BUILD)-native -j$(JOBS) --target benchmarks
	@$(BUILD)-native/bin/splatbench
	@$(BUILD)-native/bin/transferbench
	@$(BUILD)-native/bin/cagebench
	@test -f $(BUILD)-native/creature_1m.ply || $(BUILD)-native/bin/makescene scenes/creature.json --gaussians 1000000 \
	  -o $(BUILD)-native/creature_1m.ply --quiet
	@$(BUILD)-native/bin/deformbench --case ../shared/data/splats/bulba.ply:300 --case $(BUILD)-native/creature_1m.ply:500
	@# The warp-grid binding's design: grid interpolation of the cage map against the exact one.
	@! test -f ../shared/data/splats/bulba.ply || $(BUILD)-native/bin/gridbench --scene ../shared/data/splats/bulba.ply \
	  --vertices 300 --cells 16 32 64 128
	@$(BUILD)-native/bin/gridbench --scene $(BUILD)-native/creature_1m.ply --vertices 500 --cells 16 32 64 128
	@test -f $(BUILD)-native/nerf/creature/transforms_test.json || (rm -rf $(BUILD)-native/nerf/creature && \
	  $(BUILD)-native/bin/makescene scenes/creature.json -o $(BUILD)-native/creature.ply --quiet && \
	  $(BUILD)-native/bin/nerfdata --recipe scenes/creature_nerf.json $(BUILD)-native/creature.ply -o $(BUILD)-native/nerf/creature --quiet)
	@test -f $(BUILD)-native/nerf/bulba/transforms_test.json || ! test -f ../shared/data/splats/bulba.ply || \
	  (rm -rf $(BUILD)-native/nerf/bulba && $(BUILD)-native/bin/nerfdata --recipe scenes/creature_nerf.json \
	  ../shared/data/splats/bulba.ply -o $(BUILD)-native/nerf/bulba --quiet)
	@test -f $(BUILD)-native/nerf/bulba_off/transforms_test.json || ! test -f ../shared/data/splats/bulba.ply || \
	  (rm -rf $(BUILD)-native/nerf/bulba_off $(BUILD)-native/nerf/bulba_off_box && \
	  $(BUILD)-native/bin/nerfdata --recipe scenes/creature_nerf.json ../shared/data/splats/bulba.ply -o $(BUILD)-native/nerf/bulba_off \
	    --place 2,2,2,6,6,6 --distances 5,10 --no-box --quiet && \
	  $(BUILD)-native/bin/nerfdata --recipe scenes/creature_nerf.json ../shared/data/splats/bulba.ply -o $(BUILD)-native/nerf/bulba_off_box \
	    --place 2,2,2,6,6,6 --distances 5,10 --quiet)
	@$(BUILD)-native/bin/nerfbench --data $(BUILD)-native/nerf/creature --data $(BUILD)-native/nerf/bulba \
	  --data $(BUILD)-native/nerf/bulba_off --data $(BUILD)-native/nerf/bulba_off_box --eval-every 1000
	@test -f $(BUILD)-native/creature.ply || $(BUILD)-native/bin/makescene scenes/creature.json -o $(BUILD)-native/creature.ply --quiet
	@test -f $(BUILD)-native/nerf/creature.ngp || $(BUILD)-native/bin/nerftrain $(BUILD)-native/nerf/creature/transforms_train.json \
	  -o $(BUILD)-native/nerf/creature.ngp --steps 1500 --box=-2,-0.5,-1.2,2,3.2,1.2 --quiet
	@$(BUILD)-native/bin/editbench --scene $(BUILD)-native/nerf/creature.ngp --splats $(BUILD)-native/creature.ply \
	  --cameras $(BUILD)-native/nerf/creature/transforms_test.json
	@# The cage fit's acceptance: the demo's cage and its neck + tail edit as the hidden truth.
	@test -f $(BUILD)-native/fit/edit.obj || (mkdir -p $(BUILD)-native/fit && \
	  $(BUILD)-native/bin/splatdeform $(BUILD)-native/creature.ply --auto-cage 200 --export-cage $(BUILD)-native/fit/cage.obj --quiet && \
	  $(BUILD)-native/bin/cageedit $(BUILD)-native/fit/cage.obj --op bend --region box:0.45,1.15,-1,2,3,1 --axis y --along 0.5,0.87,0 \
	  --center 0.45,1.15,0 --angle 60 -o $(BUILD)-native/fit/edit_neck.obj --quiet && \
	  $(BUILD)-native/bin/cageedit $(BUILD)-native/fit/edit_neck.obj --op bend --region box:-3,0.3,-1,-0.6,1.6,1 --axis z \
	  --along -1,-0.35,0 --center -0.6,1.0,0 --angle -50 -o $(BUILD)-native/fit/edit.obj --quiet)
	@$(BUILD)-native/bin/fitbench --scene $(BUILD)-native/creature.ply --cage $(BUILD)-native/fit/cage.obj \
	  --truth $(BUILD)-native/fit/edit.obj --name creature
	@# And the real capture, its head twisted 35 degrees about the vertical as the hidden truth.
	@! test -f ../shared/data/splats/bulba.ply || test -f $(BUILD)-native/fit/bulba_twist.obj || ( \
	  $(BUILD)-native/bin/splatdeform ../shared/data/splats/bulba.ply --auto-cage 200 --export-cage $(BUILD)-native/fit/bulba_cage.obj --quiet && \
	  $(BUILD)-native/bin/cageedit $(BUILD)-native/fit/bulba_cage.obj --op twist --region box:-1,0.07,-1,1,1,1 --axis y \
	  --center 0.003,0.07,-0.011 --angle 35 -o $(BUILD)-native/fit/bulba_twist.obj --quiet)
	@! test -f ../shared/data/splats/bulba.ply || $(BUILD)-native/bin/fitbench --scene ../shared/data/splats/bulba.ply \
	  --cage $(BUILD)-native/fit/bulba_cage.obj --truth $(BUILD)-native/fit/bulba_twist.obj --name bulba
	@# A radiance field: the nerfedit examples' head tilt and tail lift as hidden truths, their inner cages fitted.
	@$(BUILD)-native/bin/fitbench --field $(BUILD)-native/nerf/creature.ngp --edit scenes/edits/creature_head_tilt.json --name head-tilt
	@$(BUILD)-native/bin/fitbench --field $(BUILD)-native/nerf/creature.ngp --edit scenes/edits/creature_tail_lift.json --name tail-lift

# Every C++ file formatted by the committed .clang-format with clang-format 14 (Debian 12's).
CXX_SOURCES = $(shell git ls-files '*.cpp' '*.h' '*.inc')
format:
	@bash scripts/install-deps.sh --with-clang-format
	@clang-format-14 -i $(CXX_SOURCES)

format-check:
	@bash scripts/install-deps.sh --with-clang-format
	@clang-format-14 --dry-run --Werror $(CXX_SOURCES) && echo "format-check: $(words $(CXX_SOURCES)) files formatted"

clean:
	rm -rf $(BUILD) $(BUILD)-native $(BUILD)-asan $(BUILD)-fuzz
