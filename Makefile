# fdd-ftc: two commands set everything up on a fresh machine.
#   make reproduce   creates .venv if needed, installs the package, regenerates every table and recording
#   make test        runs the whole test suite (and the short benchmark regression check) in the same env
PYTHON ?= python3
VENV   ?= .venv
PROFILE ?= paper
JOBS   ?= 2
# the paper profile regenerates the committed reports/; any other profile writes to reports/<profile>/ (ignored)
OUT    ?= $(if $(filter paper,$(PROFILE)),reports,reports/$(PROFILE))
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

export RERUN_ANALYTICS := 0

.PHONY: reproduce test bench bench-compare env clean mutants mutants-rejudge contenders

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,dask]"  # dask: the Dask backend, tested by make test
	touch $(STAMP)

env: $(STAMP)

reproduce: $(STAMP)
	$(BIN)/fdd-ftc reproduce all --profile $(PROFILE) --jobs $(JOBS) --out $(OUT)

# the test suite on $(JOBS) pytest-xdist workers (a test file stays on one worker, so its module fixtures run once),
# then the benchmarks in short mode in one process (timings must not share the cores): a ratio below its floor
# (benchmarks/floors.toml) fails (pytest exits 5 when it collected no test: that is a failure too, not a pass)
test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(JOBS) --dist loadfile tests; \
	rc=$$?; if [ $$rc -eq 5 ]; then echo "make test: no test ran" >&2; exit 1; fi; [ $$rc -eq 0 ] || exit $$rc; \
	$(BIN)/python -m pytest -q benchmarks --benchmark-max-time=0.05 --benchmark-min-rounds=3 --benchmark-disable-gc; \
	rc=$$?; if [ $$rc -eq 5 ]; then echo "make test: no benchmark ran" >&2; exit 1; fi; exit $$rc

# the paper profile with the shipped contenders (UKF, CMA-ES) beside the paper's methods, into reports/contenders/
contenders: $(STAMP)
	$(BIN)/fdd-ftc reproduce e1 e2 e3 e4 e5 e6 e7 e8 --profile contenders --jobs $(JOBS)

# full benchmark run, results saved as JSON; bench-compare prints the change against the committed baseline
bench: $(STAMP)
	mkdir -p benchmarks/results
	$(BIN)/python -m pytest -q benchmarks --benchmark-json=benchmarks/results/latest.json

bench-compare: bench
	$(BIN)/python benchmarks/compare.py benchmarks/baseline.json benchmarks/results/latest.json

# mutation testing of the core modules (D34; slow, not part of `make test`), group by group ([tool.fdd_ftc.mutants]
# in pyproject.toml, each in mutants/<group>/): kill rate, survivors and the equivalent ones
# (tools/mutants_equivalent.toml) to reports/mutants.md. The kernels run as Python (NUMBA_DISABLE_JIT=1) so they
# can be mutated; a group without kernels may run compiled (jit = true; tools/mutmut_run.py sets the variable);
# one worker, niced (the machine is shared). GROUPS="claims control" runs some groups; a group's
# earlier results are replaced, the other groups' kept. Each group's results are saved to reports/mutants/<group>.json
# (committed; tools/mutants_results.py), so the report and `tools/mutmut_run.py --group G run` (go on where a
# stopped run left off) work on a fresh clone.
GROUPS ?= claims decision control optim plant ekf ekf_kernel estimation optim_rest loop_kernel
MUTANT_JOBS ?= 1
mutants: $(STAMP)
	$(BIN)/python -m pip install --quiet "mutmut==3.8.1"
	for g in $(GROUPS); do mkdir -p mutants/$$g; \
	  FDD_FTC_MUTANTS=1 nice -n 19 $(BIN)/python tools/mutmut_run.py --group $$g --fresh run \
	    --max-children $(MUTANT_JOBS) > mutants/$$g/run.log 2>&1 || echo "make mutants: group $$g failed (mutants/$$g/run.log)"; \
	done
	$(BIN)/python tools/mutants_report.py reports/mutants.md

# after new tests: judge the survivors of GROUPS' last run again (every other result kept; mutants not judged yet are
# left as they are: `tools/mutmut_run.py --group G run` goes on where a stopped run left off), then the report
mutants-rejudge: $(STAMP)
	for g in $(GROUPS); do \
	  FDD_FTC_MUTANTS=1 nice -n 19 $(BIN)/python tools/mutmut_run.py --group $$g rejudge \
	    --max-children $(MUTANT_JOBS) > mutants/$$g/rejudge.log 2>&1 || echo "make mutants-rejudge: group $$g failed (mutants/$$g/rejudge.log)"; \
	done
	$(BIN)/python tools/mutants_report.py reports/mutants.md

clean:
	rm -rf reports/rrd reports/quick .pytest_cache
