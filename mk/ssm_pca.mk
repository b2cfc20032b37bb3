# ssm_pca.h extra: its unit test built with -march=native so the AVX / vector-extension kernels
# (Gram tiles, mode combination, specificity bounds) are the ones tested.  `make check-ssm-pca-native`
$(B)/test_ssm_pca_native: tests/test_ssm_pca.c ssm_pca.h tests/test_util.h | $(B)
	$(CC) $(CFLAGS_) -march=native -o $@ $< -lcmocka $(LDLIBS_)
.PHONY: check-ssm-pca-native
check-ssm-pca-native: $(B)/test_ssm_pca_native
	$(B)/test_ssm_pca_native
# ssm_pca.h fuzzing (not part of make test): make fuzz-ssm-pca [FUZZ_SSM_TIME=60]
FUZZ_SSM_TIME ?= 60
.PHONY: fuzz-ssm-pca
fuzz-ssm-pca: $(B)/fuzz_ssm_pca
	@mkdir -p $(B)/fuzz_ssm_pca_corpus
	$(B)/fuzz_ssm_pca -max_total_time=$(FUZZ_SSM_TIME) -max_len=8192 $(B)/fuzz_ssm_pca_corpus tests/fuzz/corpus/ssm_pca
# ssm_pca.h's fitting and probabilistic-model tests (tests/test_posterior.c) run in float too, and
# `make check T=posterior` runs the header's matrix.
FLOAT_posterior = SSM_PCA_USE_FLOAT
FLOAT_TESTS += $(B)/test_posterior_float
HDR_posterior = ssm_pca.h
