# shape_io.h fuzzing (not part of make test): make fuzz-io [FUZZ_IO_TIME=60]
FUZZ_IO_TIME ?= 60
.PHONY: fuzz-io
fuzz-io: $(B)/fuzz_io
	@mkdir -p $(B)/fuzz_io_corpus
	$(B)/fuzz_io -max_total_time=$(FUZZ_IO_TIME) -max_len=65536 $(B)/fuzz_io_corpus tests/fuzz/corpus/io

# the unit test once more with sio_real = float (also part of make test): make check-io-float
.PHONY: check-io-float
check-io-float: $(B)/test_io_float
	$(B)/test_io_float

# and with LPS world coordinates: make check-io-lps
.PHONY: check-io-lps
$(B)/test_io_lps: tests/test_io.c examples/shape_io.h tests/test_util.h | $(B)
	$(CC) $(CFLAGS_) -DSIO_WORLD_LPS -o $@ tests/test_io.c -lcmocka $(LDLIBS_)
check-io-lps: $(B)/test_io_lps
	$(B)/test_io_lps
