# ccbd.h extra: `make check T=ccbd` also runs the float build of its test (not added to make
# test's FLOAT_TESTS, which is already near the CI budget).
FLOAT_ccbd = CCBD_USE_FLOAT
