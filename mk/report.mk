# ssm build and its report (issue 15; examples/ssm/cmd_build.c, report.c, raster.c).
# check-report: tests/test_report.c against the tool (its Chromium part runs when `chromium` is
# installed, and skips with a printed reason otherwise). demo-synthetic: `make demo` without the
# real adrenal masks.
.PHONY: check-report demo-synthetic
check-report: $(B)/test_report $(B)/ssm
	SSM=$(B)/ssm $(B)/test_report
demo-synthetic: $(B)/ssm
	$(B)/ssm demo --out $(B)/demo --adrenal 0
# test_report includes examples/ssm/raster.c: rebuild it when the rasteriser changes.
$(B)/test_report $(B)/asan/test_report: examples/ssm/raster.c examples/ssm/report.h
