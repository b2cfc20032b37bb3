# Robustness (issue 16, items 4-7): make fuzz-all / fuzz-short, valgrind, embedded.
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
# header:MACRO:extra flags (no-stdio where the header supports it; ccbd.h's NO_MALLOC keeps the
# allocating calls, which then need a caller allocator: docs/robustness.md)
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
