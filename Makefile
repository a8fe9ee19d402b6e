# Every target sets up its own virtual environment, so on a fresh machine `make demo` and
# `make test` are the only commands needed.  CI runs `make test` (see .ci/run).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast bench fuzz lint samples clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,plot]'
	touch $(STAMP)

demo: $(STAMP)
	@mkdir -p build
	$(BIN)/lsqi-prep build sample_fems/manifest.yaml -o build/sample.h5
	$(BIN)/lsqi-prep validate build/sample.h5
	$(BIN)/python -m lsqi_prep.demo build/sample.h5

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

# One BLAS thread unless told otherwise: on a 2-core machine shared with other work, spinning
# BLAS threads make the figures depend on the load more than on the code.
bench: $(STAMP)
	OPENBLAS_NUM_THREADS=$${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=$${OMP_NUM_THREADS:-1} \
	  $(BIN)/python benchmarks/run.py

# Thousands of seeded mutations of the sample and real files, every format (tests/fuzzing.py;
# the suite runs a few hundred of them): lists each failure with its seed, exit 1 if any.
fuzz: $(STAMP)
	$(BIN)/python -m tests.fuzzing --cases $${FUZZ_CASES:-5000}

lint: $(STAMP)
	$(BIN)/ruff check lsqi_prep tests benchmarks
	$(BIN)/ruff format --check lsqi_prep tests benchmarks

samples: $(STAMP)
	$(BIN)/lsqi-prep samples sample_fems

clean:
	rm -rf $(VENV) build .pytest_cache
