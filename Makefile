# The two commands of the README: `make run` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-fast fuzz lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	$(BIN)/python -m models.winding  # the exact-winding callback (needs a C compiler; docs/integration.md)
	touch $(STAMP)

# the quickstart as a comparison of denoisers in the loop (same seeds for all)
run: $(STAMP)
	$(BIN)/losim compare scenarios/quickstart.yaml --denoisers none,lowpass,wavelet-causal --seeds 8 --out out/quickstart

# every tier: tests/unit (fast), tests/oracle (the physics against its oracles), tests/e2e (CLI, sweeps, Ray),
# tests/fuzz (hostile inputs through the CLI, about a minute)
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/pytest -n 2 --dist loadfile -q

# the unit tier only (under a minute on 2 cores once the numba cache is warm)
test-fast: $(STAMP)
	$(BIN)/pytest -n 2 --dist loadfile -q tests/unit

# the fuzz tier, longer: FUZZ_EXAMPLES cases of the cheapest target (the others scale with it; hours at 2000);
# FUZZ_SEED=N draws another fixed sequence of cases than make test's
FUZZ_EXAMPLES ?= 2000
FUZZ_SEED ?=
fuzz: $(STAMP)
	LOSIM_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) LOSIM_FUZZ_SEED=$(FUZZ_SEED) $(BIN)/pytest -n 2 --dist load -q -m fuzz tests/fuzz

bench: $(STAMP)
	$(BIN)/losim bench

clean:
	rm -rf out .pytest_cache
