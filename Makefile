# shapekit - build, test, bench.  `make test` runs everything CI runs.
CC      ?= gcc
CXX     ?= g++
OPT     ?= -O2 -g
WARN    = -Wall -Wextra -pedantic -Werror -Wshadow
CFLAGS_ = -std=c99 $(WARN) $(OPT) -I. -Iexamples -Itests
LDLIBS_ = -lm
B       = build
SAN     = -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all

TEST_SRC  := $(wildcard tests/test_*.c)
TESTS     := $(patsubst tests/%.c,$(B)/%,$(TEST_SRC))
ASAN_TESTS:= $(patsubst tests/%.c,$(B)/asan/%,$(TEST_SRC))
BENCH_SRC := $(wildcard bench/bench_*.c)
BENCHES   := $(patsubst bench/%.c,$(B)/%,$(BENCH_SRC))
SSM_SRC   := $(wildcard examples/ssm/*.c)
HEADERS   := $(wildcard *.h)
EX_HDRS   := $(wildcard examples/*.h)
FUZZ_SRC  := $(wildcard tests/fuzz/fuzz_*.c)
FUZZERS   := $(patsubst tests/fuzz/%.c,$(B)/%,$(FUZZ_SRC))

# Every header's tests run again with its real type float: test -> the macro that switches it.
FLOAT_ssm_pca      = SSM_PCA_USE_FLOAT
FLOAT_vfc          = VFC_USE_FLOAT
FLOAT_io           = SHAPE_IO_USE_FLOAT
FLOAT_simplex_mesh = SIMPLEX_MESH_USE_FLOAT
FLOAT_groom        = SIMPLEX_MESH_USE_FLOAT
FLOAT_synth        = SYNTH_USE_FLOAT
# gmm_reg.h in float through test_gmm_reg and test_gmm_place
FLOAT_gmm_reg      = GMM_REG_USE_FLOAT
FLOAT_gmm_place    = GMM_REG_USE_FLOAT
FLOAT_NAMES := ssm_pca vfc io simplex_mesh groom synth gmm_reg gmm_place
FLOAT_TESTS := $(patsubst %,$(B)/test_%_float,$(FLOAT_NAMES))
# The header a component's tests are about (its matrix in `make check`).
HDR_io    = examples/shape_io.h
HDR_synth = examples/synth.h
HDR_groom = simplex_mesh.h
HDR_gmm_place = gmm_reg.h

# Optional FFTW3 for the vfc bench's reference (the library never needs it).
HASH := \#
HAVE_FFTW := $(shell printf '%s\n' '$(HASH)include <fftw3.h>' 'int main(void){return 0;}' | $(CC) -x c - -o /dev/null -lfftw3 -lfftw3f 2>/dev/null && echo 1)
ifeq ($(HAVE_FFTW),1)
BENCH_FLAGS = -DHAVE_FFTW3
BENCH_LIBS  = -lfftw3 -lfftw3f
endif

.PHONY: all test unit asan matrix deps bench demo clean check fuzz
all: $(B)/ssm $(TESTS) $(FLOAT_TESTS)

# Per-component fragments (extra targets or flags); each owner edits only its own file.
-include $(wildcard mk/*.mk)

deps:
	@sh tests/ensure_deps.sh

$(B)/ssm: $(SSM_SRC) $(HEADERS) $(EX_HDRS) | $(B)
	$(CC) $(CFLAGS_) -o $@ $(SSM_SRC) $(LDLIBS_)
$(B)/asan/ssm: $(SSM_SRC) $(HEADERS) $(EX_HDRS) | $(B)/asan
	$(CC) $(CFLAGS_) -O1 $(SAN) -o $@ $(SSM_SRC) $(LDLIBS_)

$(B)/test_%: tests/test_%.c $(HEADERS) $(EX_HDRS) $(wildcard tests/*.c tests/*.h) | $(B)
	$(CC) $(CFLAGS_) -o $@ $< -lcmocka $(LDLIBS_)
$(B)/test_%_float: tests/test_%.c $(HEADERS) $(EX_HDRS) $(wildcard tests/*.c tests/*.h) | $(B)
	$(CC) $(CFLAGS_) -D$(FLOAT_$*) -o $@ $< -lcmocka $(LDLIBS_)
$(B)/asan/test_%: tests/test_%.c $(HEADERS) $(EX_HDRS) $(wildcard tests/*.c tests/*.h) | $(B)/asan
	$(CC) $(CFLAGS_) -O1 $(SAN) -o $@ $< -lcmocka $(LDLIBS_)

# Tests that only drive the ssm tool (their own code is the harness: shape_io/synth calls that
# test_io, test_synth and test_faults run under the sanitizers themselves): their sanitized run
# is the plain binary driving the sanitized tool ($(B)/asan/ssm, SHAPEKIT_SANITIZED=1), which is
# what that run is for; compiling the harness with ASan too cost about 30 s of CPU each.
ASAN_HARNESS := test_cli test_cli_surface test_correspondence test_report
$(patsubst %,$(B)/asan/%,$(ASAN_HARNESS)): $(B)/asan/%: $(B)/% | $(B)/asan
	cp $< $@

$(B)/bench_%: bench/bench_%.c $(HEADERS) $(EX_HDRS) | $(B)
	$(CC) $(CFLAGS_) -O3 -march=native $(BENCH_FLAGS) -o $@ $< $(BENCH_LIBS) $(LDLIBS_)

$(B) $(B)/asan:
	@mkdir -p $@

# Run the unit tests (each binary is a cmocka suite, then the float builds); tests find the ssm
# tool in $(B).
unit: deps $(TESTS) $(FLOAT_TESTS) $(B)/ssm
	@set -e; for t in $(TESTS) $(FLOAT_TESTS); do echo "== $$t"; SSM=$(B)/ssm $$t; done

asan: deps $(ASAN_TESTS) $(B)/asan/ssm
	@set -e; for t in $(ASAN_TESTS); do echo "== $$t"; SSM=$(B)/asan/ssm SHAPEKIT_SANITIZED=1 \
	  ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 $$t; done

matrix:
	@sh tests/header_matrix.sh $(HEADERS) $(EX_HDRS)

# make test: every test binary (plain, float, sanitized) and the header matrix run as separate
# jobs, TEST_JOBS at a time (2 cores on CI: about half the wall time of `make unit asan matrix`,
# which run one after the other). Each job's output goes to $(B)/log/<name>.log; a failing
# job prints its whole log, a passing one its last line. Slow jobs are listed first so the two
# cores finish together.
TEST_JOBS ?= 2
SLOW_FIRST := test_correspondence test_scale test_cli test_sphere_augment test_gmm_place
ORDERED = $(filter $(addprefix %/,$(SLOW_FIRST)),$(1)) $(filter-out $(addprefix %/,$(SLOW_FIRST)),$(1))
UNIT_RUNS := $(patsubst $(B)/%,run-unit/%,$(call ORDERED,$(TESTS)) $(FLOAT_TESTS))
ASAN_RUNS := $(patsubst $(B)/asan/%,run-asan/%,$(call ORDERED,$(ASAN_TESTS)))
test: deps
	@$(MAKE) --no-print-directory -j$(TEST_JOBS) $(TESTS) $(FLOAT_TESTS) $(B)/ssm $(ASAN_TESTS) $(B)/asan/ssm $(FUZZ_TEST_BUILD) $(B)/log
	@$(MAKE) --no-print-directory -j$(TEST_JOBS) $(wordlist 1,2,$(ASAN_RUNS)) run-matrix $(wordlist 3,999,$(ASAN_RUNS)) $(UNIT_RUNS) $(FUZZ_TEST_RUNS) $(EXTRA_TEST_RUNS)
	@echo "make test: all passed"
run-unit/%: | $(B)/log
	@t0=$$(date +%s); if SSM=$(B)/ssm $(B)/$* > $(B)/log/$*.log 2>&1; then echo "== ok   $(B)/$* ($$(($$(date +%s) - t0)) s): $$(tail -n 1 $(B)/log/$*.log)"; \
	 else cat $(B)/log/$*.log; echo "== FAIL $(B)/$* (log: $(B)/log/$*.log)"; exit 1; fi
run-asan/%: | $(B)/log
	@t0=$$(date +%s); if SSM=$(B)/asan/ssm SHAPEKIT_SANITIZED=1 ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
	   $(B)/asan/$* > $(B)/log/asan_$*.log 2>&1; then echo "== ok   $(B)/asan/$* ($$(($$(date +%s) - t0)) s): $$(tail -n 1 $(B)/log/asan_$*.log)"; \
	 else cat $(B)/log/asan_$*.log; echo "== FAIL $(B)/asan/$* (log: $(B)/log/asan_$*.log)"; exit 1; fi
run-matrix: | $(B)/log
	@t0=$$(date +%s); if sh tests/header_matrix.sh $(HEADERS) $(EX_HDRS) > $(B)/log/matrix.log 2>&1; then echo "== ok   matrix ($$(($$(date +%s) - t0)) s): $$(tail -n 1 $(B)/log/matrix.log)"; \
	 else cat $(B)/log/matrix.log; echo "== FAIL matrix (log: $(B)/log/matrix.log)"; exit 1; fi
$(B)/log:
	@mkdir -p $@
.PHONY: run-matrix

# One component: make check T=ssm_pca   (its test plain, in float and sanitized, and the matrix of
# its header)
CHECK_HDR = $(or $(HDR_$(T)),$(wildcard $(T).h))
check: deps $(B)/test_$(T) $(B)/asan/test_$(T) $(if $(FLOAT_$(T)),$(B)/test_$(T)_float)
	SSM=$(B)/ssm $(B)/test_$(T)
	$(if $(FLOAT_$(T)),SSM=$(B)/ssm $(B)/test_$(T)_float)
	SSM=$(B)/ssm SHAPEKIT_SANITIZED=1 $(B)/asan/test_$(T)
	$(if $(CHECK_HDR),sh tests/header_matrix.sh $(CHECK_HDR))

# libFuzzer harnesses in tests/fuzz (clang): `make fuzz` runs each FUZZ_TIME s (mk/robust.mk),
# `make fuzz-build` builds them, `make fuzz-<name>` runs one (mk/*.mk).
$(B)/fuzz_%: tests/fuzz/fuzz_%.c $(HEADERS) $(EX_HDRS) | $(B)
	clang -std=c99 -g -O1 -I. -Iexamples -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -Wno-pass-failed -o $@ $< -lm

bench: $(BENCHES)
	@set -e; for b in $(BENCHES); do echo "== $$b"; $$b; done

demo: $(B)/ssm
	$(B)/ssm demo --out $(B)/demo

clean:
	rm -rf $(B)
