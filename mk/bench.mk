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
