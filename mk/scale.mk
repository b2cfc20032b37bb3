# Cohort scale (issue 20): the README's batch-engine recipes on a small synthetic cohort.
#   make scale-parallel   GNU parallel (part of make test: about 20 s; skips, saying so, without parallel)
#   make scale-slurm      one-node Slurm started on localhost (not in make test: 30-60 s of daemon
#                         start-up and scheduling; skips, saying so, when Slurm cannot start)
#   make bench-scale      bench/bench_scale (10^3 and 10^4 subjects through shards; minutes)
.PHONY: scale-parallel scale-slurm bench-scale run-scale-parallel
scale-parallel: $(B)/ssm
	sh tests/scale_parallel.sh $(B)/ssm
scale-slurm: $(B)/ssm
	sh tests/scale_slurm.sh $(B)/ssm
bench-scale: $(B)/bench_scale $(B)/ssm
	$(B)/bench_scale --ssm $(B)/ssm
EXTRA_TEST_RUNS += run-scale-parallel
run-scale-parallel: | $(B)/log
	@if sh tests/scale_parallel.sh $(B)/ssm > $(B)/log/scale_parallel.log 2>&1; then echo "== ok   scale_parallel: $$(tail -n 1 $(B)/log/scale_parallel.log)"; \
	 else cat $(B)/log/scale_parallel.log; echo "== FAIL scale_parallel (log: $(B)/log/scale_parallel.log)"; exit 1; fi
