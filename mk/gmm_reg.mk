# gmm_reg.h fuzzing (not part of make test): make fuzz-gmm-reg [FUZZ_GMM_TIME=60]
# ($(B)/fuzz_gmm_reg is built by the Makefile's fuzz_% rule.)
FUZZ_GMM_TIME ?= 60
.PHONY: fuzz-gmm-reg
fuzz-gmm-reg: $(B)/fuzz_gmm_reg
	@mkdir -p $(B)/fuzz_gmm_reg_corpus
	$(B)/fuzz_gmm_reg -max_total_time=$(FUZZ_GMM_TIME) -max_len=4096 -timeout=10 $(B)/fuzz_gmm_reg_corpus

# Issue 12: this bench against an older gmm_reg.h (GMM_BASE, a git revision; default the commit
# before gmm_reg.h 0.5.0), back to back, then the differences of their outputs:
#   make bench-gmm-compare [GMM_BASE=rev]   (about a minute of CPU plus the 20k x 20k exact
#   objective the bench evaluates at the truncated result, ~10 s per build)
GMM_BASE ?= b364129
GMM_CASES = "gmm 2000 exact" "gmm 20000" "nicp 2500" "nicp 10000" "nicp 40000"
.PHONY: bench-gmm-compare
bench-gmm-compare: $(B)/bench_gmm_reg
	@mkdir -p $(B)/gmm_base $(B)/gmm_dump_old $(B)/gmm_dump_new
	git show $(GMM_BASE):gmm_reg.h > $(B)/gmm_base/gmm_reg.h
	$(CC) -I$(B)/gmm_base $(CFLAGS_) -O3 -march=native -o $(B)/bench_gmm_reg_base bench/bench_gmm_reg.c $(LDLIBS_)
	@for c in $(GMM_CASES); do \
	  echo "== before ($(GMM_BASE)): $$c"; BENCH_DUMP_DIR=$(B)/gmm_dump_old $(B)/bench_gmm_reg_base $$c | sed 1,3d; \
	  echo "== after: $$c"; BENCH_DUMP_DIR=$(B)/gmm_dump_new $(B)/bench_gmm_reg $$c | sed 1,3d; done
	@echo "== outputs, after against before"; $(B)/bench_gmm_reg compare $(B)/gmm_dump_old $(B)/gmm_dump_new
