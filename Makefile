# Every target sets up its own virtual environment, so on a fresh machine `make demo` and
# `make test` are the only commands needed.  CI runs `make test` (see .ci/run).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast bench fuzz lint samples clean c-runtime c-tests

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
	$(BIN)/lsqi-prep build sample_fems/boosters/manifest.yaml -o build/boosters.h5
	$(BIN)/lsqi-prep validate build/boosters.h5
	$(BIN)/python -m lsqi_prep.demo build/boosters.h5

test: $(STAMP) c-tests
	$(BIN)/python -m pytest -q -rs

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

# One BLAS thread unless told otherwise: on a 2-core machine shared with other work, spinning
# BLAS threads make the figures depend on the load more than on the code.
bench: $(STAMP) c-bench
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

# ---------------------------------------------------------------------------- the C runtime
# runtimes/c: C99 and the HDF5 C library (Debian: libhdf5-dev; pkg-config finds it, or set
# HDF5_CFLAGS and HDF5_LIBS).  `c-runtime` builds the library and the example program and fails
# without a compiler or HDF5; `c-tests` (run by `make test`) also builds the test driver plain,
# with AddressSanitizer + UBSan and with ThreadSanitizer, or says why it cannot (and then fails
# when LSQI_REQUIRE_C is set, as in CI).
HDF5_CFLAGS ?= $(shell pkg-config --cflags hdf5 2>/dev/null)
HDF5_LIBS   ?= $(shell pkg-config --libs hdf5 2>/dev/null || echo -lhdf5)
C_STD   := -std=c99 -Wall -Wextra -Wpedantic -Wshadow -Wstrict-prototypes -Werror
# No contraction into fused multiply-adds: the runtime then rounds as the Python runtime does.
C_OPT   := -O2 -ffp-contract=off
C_DIR   := build/c
C_LIB   := $(C_DIR)/liblsqi_runtime.a
C_CORE  := runtimes/c/lsqi_runtime.c runtimes/c/lsqi_runtime.h
C_CHECK := runtimes/c/tests/lsqi_check.c
# The test driver counts the runtime's allocations during apply (GNU ld's --wrap).
C_WRAP  := -DLSQI_COUNT_ALLOC -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc
C_FOUND  = $(shell printf '\043include <hdf5.h>\nint main(void) { return H5open() < 0; }\n' | \
             $(CC) -x c - -o /dev/null $(HDF5_CFLAGS) $(HDF5_LIBS) >/dev/null 2>&1 && echo yes)
C_MISSING = C runtime: no C compiler ($(CC)) with the HDF5 C library found \
            (Debian: apt-get install gcc libhdf5-dev pkg-config; or set HDF5_CFLAGS, HDF5_LIBS)

c-runtime: $(C_LIB) $(C_DIR)/lsqi-transition

c-tests:
	@if [ "$(C_FOUND)" = yes ]; then \
	  $(MAKE) --no-print-directory c-runtime $(C_DIR)/lsqi-check $(C_DIR)/asan/lsqi-check \
	    $(C_DIR)/asan/lsqi-transition $(C_DIR)/tsan/lsqi-check; \
	else \
	  echo "$(C_MISSING): C runtime tests SKIPPED"; \
	  if [ -n "$$LSQI_REQUIRE_C" ]; then echo "LSQI_REQUIRE_C is set: failing"; exit 1; fi; \
	fi

c-bench:
	@if [ "$(C_FOUND)" = yes ]; then $(MAKE) --no-print-directory $(C_DIR)/lsqi-bench; \
	else echo "$(C_MISSING): no C figures"; fi

$(C_DIR)/lsqi_runtime.o: $(C_CORE)
	@mkdir -p $(@D)
	$(CC) $(C_STD) $(C_OPT) $(HDF5_CFLAGS) -c $< -o $@

$(C_LIB): $(C_DIR)/lsqi_runtime.o
	$(AR) rcs $@ $^

$(C_DIR)/lsqi-transition: runtimes/c/lsqi_transition.c $(C_LIB)
	@mkdir -p $(@D)
	$(CC) $(C_STD) $(C_OPT) $(HDF5_CFLAGS) $< $(C_LIB) $(HDF5_LIBS) -lm -o $@

$(C_DIR)/lsqi-bench: benchmarks/lsqi_bench.c $(C_LIB)
	@mkdir -p $(@D)
	$(CC) $(C_STD) $(C_OPT) $(HDF5_CFLAGS) $< $(C_LIB) $(HDF5_LIBS) -lm -o $@

$(C_DIR)/lsqi-check: $(C_CHECK) $(C_CORE)
	@mkdir -p $(@D)
	$(CC) $(C_STD) $(C_OPT) $(HDF5_CFLAGS) $(C_CHECK) runtimes/c/lsqi_runtime.c \
	  $(C_WRAP) $(HDF5_LIBS) -lm -lpthread -o $@

# Sanitizer builds compile the runtime into each program.
C_SAN_asan := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all
C_SAN_tsan := -O1 -g -fsanitize=thread

$(C_DIR)/%/lsqi-check: $(C_CHECK) $(C_CORE)
	@mkdir -p $(@D)
	$(CC) $(C_STD) -ffp-contract=off $(C_SAN_$*) $(HDF5_CFLAGS) $(C_CHECK) \
	  runtimes/c/lsqi_runtime.c $(C_WRAP) $(HDF5_LIBS) -lm -lpthread -o $@

$(C_DIR)/%/lsqi-transition: runtimes/c/lsqi_transition.c $(C_CORE)
	@mkdir -p $(@D)
	$(CC) $(C_STD) -ffp-contract=off $(C_SAN_$*) $(HDF5_CFLAGS) $< runtimes/c/lsqi_runtime.c \
	  $(HDF5_LIBS) -lm -o $@
