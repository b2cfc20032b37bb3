# vfc.h extras: the program that measures the defaults table in vfc.h's doc block.
$(B)/vfc_defaults: bench/vfc_defaults.c vfc.h examples/synth.h | $(B)
	$(CC) $(CFLAGS_) -O3 -march=native -o $@ $< $(LDLIBS_)

# The top-level FFTW probe passes a literal "\#include" to the compiler with GNU make 4.3
# (it never detects FFTW), so the vfc bench probes for itself.
VFC_FFTW := $(shell printf '%s\n' '#include <fftw3.h>' 'int main(void){return 0;}' | $(CC) -x c - -o /dev/null -lfftw3 -lfftw3f 2>/dev/null && echo 1)
ifeq ($(VFC_FFTW),1)
$(B)/bench_vfc: bench/bench_vfc.c vfc.h | $(B)
	$(CC) $(CFLAGS_) -O3 -march=native -DHAVE_FFTW3 -o $@ $< -lfftw3 -lfftw3f $(LDLIBS_)
endif
