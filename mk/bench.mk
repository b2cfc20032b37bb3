# Benches built twice (issue 12): with the flags a user who copies a header gets (-O2, no -march)
# as $(B)/bench_<name>_O2, and as before with -O3 -march=native ($(B)/bench_<name>); `make bench`
# runs both builds of every bench, each prints the ISA it was compiled for (ssm_pca: the kernel
# path taken too). `make bench-quick`: the ssm_pca headline rows (50x10242, 200x10242,
# 200x40962: GPA, Gram + eigen, whole ssm_pca_ws against numpy's Gram route, sklearn, numpy GPA),
# both builds, about a minute of CPU. numpy uses the BLAS it finds; BENCH_BLAS_DIR=dir puts dir
# first on its library path (e.g. OpenBLAS unpacked from libopenblas0-pthread's .deb with
# `apt-get download` + `dpkg -x`, without switching the system's BLAS alternative).
BENCH_BLAS_DIR ?=
BENCHES_O2 := $(patsubst bench/%.c,$(B)/%_O2,$(BENCH_SRC))
BENCHES += $(BENCHES_O2)
# warnings shown but not fatal here: at plain -O2 gcc 12 reports a maybe-uninitialized false
# positive in bench_sph_demons.c (ids, malloc'd before use) that the -O3 build does not
$(B)/bench_%_O2: bench/bench_%.c $(HEADERS) $(EX_HDRS) | $(B)
	$(CC) -std=c99 $(filter-out -Werror,$(WARN)) -O2 -g -I. -Iexamples -Itests $(BENCH_FLAGS) -o $@ $< $(BENCH_LIBS) $(LDLIBS_)
.PHONY: bench-quick
bench-quick: $(B)/bench_ssm_pca_O2 $(B)/bench_ssm_pca
	@for b in $^; do echo "== $$b --quick (load $$(cut -d' ' -f1-3 /proc/loadavg))"; \
	  SSM_BENCH_BLAS_DIR=$(BENCH_BLAS_DIR) $$b --quick; done

# `ssm model` on 200 binary VTK files of 40962 points (issue 12's target: under 1 s of CPU for the
# whole process, one thread), and the same steps stage by stage: make bench-model
# [BENCH_MODEL_SSM="build/ssm_before build/ssm"] (several tools alternate, their models are
# compared byte for byte) [BENCH_MODEL_ARGS="--reps 5 --ascii ..."]. The files (197 MB, seed
# 12345) are written once to BENCH_MODEL_DIR.
BENCH_MODEL_DIR ?= /tmp/shapekit_bench_model
BENCH_MODEL_SSM ?= $(B)/ssm
BENCH_MODEL_ARGS ?=
.PHONY: bench-model
bench-model: $(B)/bench_model_cli_O2 $(B)/ssm
	@echo "== $(B)/bench_model_cli_O2 (load $$(cut -d' ' -f1-3 /proc/loadavg))"
	@$(B)/bench_model_cli_O2 --dir $(BENCH_MODEL_DIR) $(foreach s,$(BENCH_MODEL_SSM),--ssm $(s)) $(BENCH_MODEL_ARGS)
