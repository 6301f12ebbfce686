# The two commands of the README:
#   make demo   - set up everything, then run the main job on the MuJoCo robot
#   make test   - set up everything, then lint and run the test suite
SHELL := /bin/bash
ENV := source scripts/env.sh &&

.PHONY: setup demo test test-slow lint bench
setup:
	@scripts/setup.sh

demo: setup
	@$(ENV) bruce demo

lint: setup
	@$(ENV) ruff check .

test: setup lint
	@$(ENV) python -m pytest

test-slow: setup
	@$(ENV) python -m pytest -m "slow or not slow"

bench: setup
	@$(ENV) bruce bench sim --out bench_out/sim && bruce bench estimator --out bench_out/estimator && \
		bruce bench planner --out bench_out/planner && bruce bench wbc --out bench_out/wbc && \
		bruce bench bus --out bench_out/bus && bruce bench perf --seconds 60 --out bench_out/perf && \
		bruce bench ros --out bench_out/ros && bruce bench fakehw --out bench_out/fakehw && \
		bruce bench robustness --out bench_out/robustness && \
		python scripts/gen_benchmarks_md.py bench_out > docs/benchmarks.md
