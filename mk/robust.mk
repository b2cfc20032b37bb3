# Robustness (issue 16, items 4-7): make fuzz, valgrind, embedded (and make test's short fuzz pass).
# docs/robustness.md says what each covers, for how long, and what was found.

# --- embedded: each header cross-compiled for Cortex-M4F -------------------------------------
# Float configuration, no malloc, no stdio where the header has the switch; the object's
# .text/.data/.bss from arm-none-eabi-size. -Werror: a warning on this target (AAPCS short
# enums, 32-bit size_t) is a bug like any other.
ARM_CC   ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
ARM_NM   ?= arm-none-eabi-nm
EMB_CFLAGS = -std=c99 -Wall -Wextra -pedantic -Werror -Os -mthumb -mcpu=cortex-m4 \
             -mfloat-abi=hard -mfpu=fpv4-sp-d16 -ffunction-sections -fdata-sections -I. -Iexamples
# header:MACRO:extra flags (no-stdio where the header supports it; ccbd.h's NO_MALLOC keeps one
# allocating call, ccbd_model_create, which then needs a caller allocator: docs/ccbd.md)
EMB_LIST = simplex_mesh.h:SIMPLEX_MESH: vfc.h:VFC: gmm_reg.h:GMM_REG: ssm_pca.h:SSM_PCA:-DSSM_PCA_NO_STDIO \
           sph_demons.h:SPH_DEMONS: ccbd.h:CCBD: examples/shape_io.h:SHAPE_IO:-DSIO_NO_STDIO \
           examples/synth.h:SYNTH:
.PHONY: embedded
embedded: | $(B)
	@command -v $(ARM_CC) >/dev/null 2>&1 || { echo "embedded: $(ARM_CC) not found (Debian: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)"; exit 1; }
	@mkdir -p $(B)/embedded; set -e; \
	 echo "embedded: $$($(ARM_CC) --version | head -1)"; \
	 echo "flags: -Os -mthumb -mcpu=cortex-m4 -mfloat-abi=hard -mfpu=fpv4-sp-d16, X_USE_FLOAT + X_NO_MALLOC (+ no-stdio)"; \
	 printf '%-22s %7s %6s %5s  %-11s %s\n' header .text .data .bss "soft double" "libc/libm symbols used"; \
	 for e in $(EMB_LIST); do \
	   h=$${e%%:*}; r=$${e#*:}; M=$${r%%:*}; X=$${r#*:}; n=$$(basename $$h .h); o=$(B)/embedded/$$n.o; \
	   printf '#define %s_IMPLEMENTATION\n#include "%s"\n' $$M $$n.h > $(B)/embedded/$$n.c; \
	   $(ARM_CC) $(EMB_CFLAGS) -D$${M}_USE_FLOAT -D$${M}_NO_MALLOC $$X -c $(B)/embedded/$$n.c -o $$o; \
	   set -- $$($(ARM_SIZE) $$o | tail -1); \
	   u=$$($(ARM_NM) -u $$o | awk '{print $$2}'); \
	   bad=$$(echo "$$u" | grep -x 'malloc\|calloc\|realloc\|free\|fopen\|fclose\|fread\|fwrite\|printf\|fprintf\|puts' | tr '\n' ' '); \
	   [ -z "$$bad" ] || { echo "embedded: $$h references $$bad under no-malloc/no-stdio"; exit 1; }; \
	   d=no; echo "$$u" | grep -q '^__aeabi_d' && d=yes; \
	   printf '%-22s %7s %6s %5s  %-11s %s\n' $$h $$1 $$2 $$3 $$d "$$(echo "$$u" | grep -v '^__aeabi' | tr '\n' ' ')"; \
	 done

# --- host side of the embedded build: tests/test_embedded.c (each header's no-malloc path with
# a static workspace) is a normal tests/test_*.c, so make test runs it plain and sanitized.

# --- valgrind: every test binary (plain and float builds) and every ssm run they start ------
# memcheck with leak check; --trace-children follows the tests into $(B)/ssm, whether they
# fork+exec it or start it through system()'s /bin/sh (the shell is traced so that its child is;
# programs under /usr, /sbin, /root, /opt -- rm, cmp, gzip, python -- are skipped). Every process
# writes its own log ($(B)/log/vg/<test>/<pid>.log, -q: empty when clean), so a report from an
# ssm run whose failure a test expects (exit 1 or 2) still fails the binary: a binary is clean
# when it exits 0 and every log is empty. SHAPEKIT_SANITIZED=1 picks the tests' smaller
# sanitizer-sized cases (valgrind is ~20-50x slower). One binary at a time (VG_JOBS), niced
# (VG_NICE); each line gives the binary's wall time. tests/valgrind.supp: system noise only.
# No --track-origins (it doubles the time): add it to VG_FLAGS to find where an uninitialised
# value came from. SHAPEKIT_VALGRIND=1 lets the slowest tests shrink their largest cases.
# The log directory and the suppressions file are absolute paths: a test that cds before
# starting the tool (test_scale) made valgrind fail to open relative ones in the child.
VALGRIND ?= valgrind
VG_JOBS  ?= 1
VG_NICE  ?= nice -n 10
VG_FLAGS ?= --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite,indirect \
            --show-leak-kinds=definite,indirect -q --suppressions=$(abspath tests/valgrind.supp) \
            --trace-children=yes --trace-children-skip='/usr/*,/sbin/*,/root/*,/opt/*'
VG_TESTS ?= $(TESTS) $(FLOAT_TESTS)
VG_RUNS = $(patsubst $(B)/%,run-vg/%,$(call ORDERED,$(VG_TESTS)))
.PHONY: valgrind
valgrind: deps
	@command -v $(VALGRIND) >/dev/null 2>&1 || { echo "valgrind: not installed (apt-get install valgrind)"; exit 1; }
	@$(MAKE) --no-print-directory -j$(TEST_JOBS) $(VG_TESTS) $(B)/ssm $(B)/log
	@$(MAKE) --no-print-directory -j$(VG_JOBS) $(VG_RUNS)
	@echo "make valgrind: clean ($(words $(VG_TESTS)) binaries and the ssm runs they start)"
run-vg/%: | $(B)/log
	@d=$(abspath $(B)/log/vg/$*); rm -rf $$d; mkdir -p $$d; t0=$$(date +%s); \
	 SSM=$(B)/ssm SHAPEKIT_SANITIZED=1 SHAPEKIT_VALGRIND=1 $(VG_NICE) $(VALGRIND) $(VG_FLAGS) --log-file=$$d/%p.log \
	   $(B)/$* > $(B)/log/vg_$*.log 2>&1; rc=$$?; t=$$(( $$(date +%s) - t0 )); \
	 bad=$$(find $$d -name '*.log' -size +0 | wc -l); n=$$(ls $$d | wc -l); \
	 if [ $$rc = 0 ] && [ $$bad = 0 ]; then echo "== ok   valgrind $(B)/$*: $${t} s, $$n processes clean; $$(tail -n 1 $(B)/log/vg_$*.log)"; \
	 else cat $(B)/log/vg_$*.log; for f in $$(find $$d -name '*.log' -size +0); do echo "--- $$f"; cat $$f; done; \
	   echo "== FAIL valgrind $(B)/$*: exit $$rc, $$bad of $$n process logs with reports, $${t} s (logs: $(B)/log/vg_$*.log, $$d)"; exit 1; fi

# --- fuzzing: every harness in tests/fuzz for FUZZ_TIME seconds --------------------------------
# make fuzz [FUZZ_TIME=60]: each harness in turn from its seeds (tests/fuzz/corpus/<name>) plus
# the corpus it grew before ($(B)/fuzz/<name>/corpus); prints executions and crashes per
# harness, crash inputs in $(B)/fuzz/<name>/ (replay: $(B)/fuzz_<name> FILE). make test runs a
# short pass (FUZZ_SHORT_TIME each, from the seeds only) and skips, saying so, without clang's
# libFuzzer runtime. `make fuzz-build` only builds the harnesses.
FUZZ_TIME       ?= 60
FUZZ_SHORT_TIME ?= 2
FUZZ_NAMES := $(patsubst tests/fuzz/fuzz_%.c,%,$(FUZZ_SRC))
FUZZ_MAXLEN_io = 65536
FUZZ_MAXLEN_ssm_pca = 8192
HAVE_LIBFUZZER = $(shell printf 'int LLVMFuzzerTestOneInput(const unsigned char *d, unsigned long n){(void)d;(void)n;return 0;}\n' | \
  clang -x c - -fsanitize=fuzzer -o /dev/null 2>/dev/null && echo 1)
FUZZ_TEST_BUILD = $(if $(HAVE_LIBFUZZER),$(FUZZERS))
FUZZ_TEST_RUNS  = $(addprefix run-fuzz/,$(FUZZ_NAMES))
.PHONY: fuzz fuzz-build
fuzz-build: $(FUZZERS)
fuzz:
	@[ -n "$(HAVE_LIBFUZZER)" ] || { echo "fuzz: clang's libFuzzer runtime not found (Debian: apt-get install clang)"; exit 1; }
	@$(MAKE) --no-print-directory -j$(TEST_JOBS) $(FUZZERS) $(B)/log
	@set -e; fail=0; for n in $(FUZZ_NAMES); do \
	   $(MAKE) --no-print-directory fuzz-one N=$$n T=$(FUZZ_TIME) GROW=1 || fail=1; done; \
	 [ $$fail = 0 ] && echo "make fuzz: no crash ($(words $(FUZZ_NAMES)) harnesses, $(FUZZ_TIME) s each)" || { echo "make fuzz: CRASHES (see above)"; exit 1; }
# One harness: N=name T=seconds [GROW=1: keep the grown corpus in $(B)/fuzz/N/corpus].
.PHONY: fuzz-one
fuzz-one: | $(B)/log
	@d=$(B)/fuzz/$(N); mkdir -p $$d/corpus $$d/run; rm -f $$d/run/*; \
	 seeds=""; [ -d tests/fuzz/corpus/$(N) ] && seeds=tests/fuzz/corpus/$(N); \
	 if [ -n "$(GROW)" ]; then dirs="$$d/corpus $$seeds"; else dirs="$$d/run $$seeds"; fi; \
	 $(B)/fuzz_$(N) -max_total_time=$(T) -timeout=20 -rss_limit_mb=2048 -max_len=$(or $(FUZZ_MAXLEN_$(N)),4096) \
	   -print_final_stats=1 -artifact_prefix=$$d/ $$dirs > $(B)/log/fuzz_$(N).log 2>&1; rc=$$?; \
	 ex=$$(sed -n 's/^stat::number_of_executed_units: *//p' $(B)/log/fuzz_$(N).log | tail -1); \
	 cr=$$(ls $$d | grep -c '^\(crash\|leak\|timeout\|oom\)-' || true); \
	 if [ $$rc = 0 ]; then echo "== ok   fuzz_$(N): $${ex:-?} executions in $(T) s, 0 crashes ($$(ls $$seeds 2>/dev/null | wc -l) seeds)"; \
	 else tail -n 40 $(B)/log/fuzz_$(N).log; echo "== FAIL fuzz_$(N): $${ex:-?} executions, exit $$rc, $$cr crash file(s) in $$d (log: $(B)/log/fuzz_$(N).log)"; exit 1; fi
run-fuzz/%: | $(B)/log
	@if [ -z "$(HAVE_LIBFUZZER)" ]; then echo "== skip fuzz_$*: clang's libFuzzer runtime not found (apt-get install clang)"; \
	 else $(MAKE) --no-print-directory fuzz-one N=$* T=$(FUZZ_SHORT_TIME); fi
# make fuzz-<name> (fuzz-io, fuzz-gmm-reg, ... as the component fragments spell them) stay.
