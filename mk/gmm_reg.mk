# gmm_reg.h fuzzing (not part of make test): make fuzz-gmm-reg [FUZZ_GMM_TIME=60]
# ($(B)/fuzz_gmm_reg is built by the Makefile's fuzz_% rule.)
FUZZ_GMM_TIME ?= 60
.PHONY: fuzz-gmm-reg
fuzz-gmm-reg: $(B)/fuzz_gmm_reg
	@mkdir -p $(B)/fuzz_gmm_reg_corpus
	$(B)/fuzz_gmm_reg -max_total_time=$(FUZZ_GMM_TIME) -max_len=4096 -timeout=10 $(B)/fuzz_gmm_reg_corpus
