# sph_demons.h extras, not part of make test (its CI budget is spent):
#   make check-sph-demons-float     the unit test with sphd_real = float
#   make fuzz-sph-demons [FUZZ_SPHD_TIME=60]   the libFuzzer harness (built by the fuzz_% rule)
$(B)/test_sph_demons_float: tests/test_sph_demons.c sph_demons.h tests/test_util.h | $(B)
	$(CC) $(CFLAGS_) -DSPH_DEMONS_USE_FLOAT -o $@ $< -lcmocka $(LDLIBS_)
.PHONY: check-sph-demons-float fuzz-sph-demons
check-sph-demons-float: $(B)/test_sph_demons_float
	$(B)/test_sph_demons_float
FUZZ_SPHD_TIME ?= 60
fuzz-sph-demons: $(B)/fuzz_sph_demons
	@mkdir -p $(B)/fuzz_sph_demons_corpus
	$(B)/fuzz_sph_demons -max_total_time=$(FUZZ_SPHD_TIME) -max_len=4096 -timeout=10 $(B)/fuzz_sph_demons_corpus
# tests/test_spharm.c (the SPHARM calls of sph_demons.h) in float:  make check-spharm-float
$(B)/test_spharm_float: tests/test_spharm.c sph_demons.h examples/synth.h tests/test_util.h | $(B)
	$(CC) $(CFLAGS_) -DSPH_DEMONS_USE_FLOAT -o $@ $< -lcmocka $(LDLIBS_)
.PHONY: check-spharm-float
check-spharm-float: $(B)/test_spharm_float
	$(B)/test_spharm_float
