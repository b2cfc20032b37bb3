# synth.h: its unit test again with float storage (SYNTH_USE_FLOAT; also part of make test).
.PHONY: check-synth-float
check-synth-float: $(B)/test_synth_float
	$(B)/test_synth_float
