# The README's two commands: `make demo` (the main job on a shipped model) and `make test`
# (the whole suite). Both install missing build dependencies first (scripts/deps.sh).

CARGO ?= cargo

.PHONY: deps deps-browser demo test explore build docs figures python web

deps:
	@scripts/deps.sh

# Chromium, for the workbench's browser tests (tests/browser.rs).
deps-browser:
	@scripts/deps-browser.sh

build: deps
	$(CARGO) build --release --locked

# The study's headline: the chapter 5 clipper with and without springs at 100 Hz (the supply
# voltage found for each), the power of each and the saving.
demo: build
	./target/release/bondsim run models/clipper/ch5.json --analysis at_f

# Release build: the solver reference runs are slow unoptimised. The property tests' seed is
# fixed so that every run, and CI, tries the same cases: a red suite always means a change.
# Then the Python package (scripts/python.sh): built into .venv from the same target/, its tests
# and the notebook docs/notebooks/clipper.ipynb executed. deps-browser installs Chromium for
# tests/browser.rs.
test: deps deps-browser
	PROPTEST_RNG_SEED=$${PROPTEST_RNG_SEED:-20261213} $(CARGO) test --release --locked
	scripts/python.sh --test --after-cargo-test

# The Python package alone, installed into .venv (docs/python.md).
python: deps
	scripts/python.sh

# The property tests with fresh random seeds and 100 times the cases, to find new failures; a
# failure's seed is saved in a *.proptest-regressions file, to commit with the fix.
explore: deps
	env -u PROPTEST_RNG_SEED PROPTEST_CASES=$${PROPTEST_CASES:-40000} \
		$(CARGO) test --release --locked --lib --test robustness -- never_panic is_simplified

# Regenerates the clipper study's figures and tables in docs/figures/ (see docs/clipper.md).
figures: build
	scripts/figures.sh

# Regenerates docs/components.md and docs/errors.md from the registry.
docs: build
	./target/release/bondsim docs components > docs/components.md
	./target/release/bondsim docs errors > docs/errors.md

# Fuzzing (issue 15; docs/robustness.md, "Fuzzing"): each target of fuzz/ for FUZZ_RUNS
# executions, one job at a time, with libFuzzer's limits: 2 GB of memory, 10 s an input. A crash,
# a timeout or an out-of-memory fails the run, and its reproducer is in fuzz/artifacts/<target>/.
# Needs the nightly toolchain and cargo-fuzz (installed when missing). Builds in FUZZ_TARGET_DIR.
FUZZ_RUNS ?= 1000000
FUZZ_TARGETS ?= check_text expr compile_model
FUZZ_TARGET_DIR ?= $(CURDIR)/target/fuzz
# The targets are safe Rust over bondsim's safe API, but for the solver's FFI: no sanitizer by
# default (libFuzzer's own limits still hold). FUZZ_SANITIZER=address for ASan.
FUZZ_SANITIZER ?= none
FUZZ_FLAGS ?=
FUZZ = CARGO_TARGET_DIR=$(FUZZ_TARGET_DIR) $(CARGO) +nightly fuzz

.PHONY: fuzz fuzz-smoke fuzz-deps fuzz-seed

fuzz-deps: deps
	@$(CARGO) +nightly --version >/dev/null 2>&1 || { echo "fuzz: needs the nightly toolchain: rustup toolchain install nightly" >&2; exit 1; }
	@$(CARGO) +nightly fuzz --version >/dev/null 2>&1 || { echo "fuzz: cargo-fuzz is missing; installing it (cargo install cargo-fuzz --locked)"; $(CARGO) install cargo-fuzz --locked; }

fuzz-seed:
	@fuzz/seed.sh

# max_len per target: whole model files for check_text; generator choices for compile_model;
# one value (and the 8 bytes of the point) for expr.
fuzz_max_len_check_text = 16384
fuzz_max_len_compile_model = 4096
fuzz_max_len_expr = 512

fuzz: fuzz-deps fuzz-seed
	@for t in $(FUZZ_TARGETS); do $(MAKE) --no-print-directory fuzz-run-$$t || exit 1; done

fuzz-run-%:
	@echo "fuzz: $*, $(FUZZ_RUNS) executions"
	@$(FUZZ) run --fuzz-dir fuzz -s $(FUZZ_SANITIZER) $* $(CURDIR)/fuzz/corpus/$* -- \
		-runs=$(FUZZ_RUNS) -rss_limit_mb=2048 -malloc_limit_mb=2048 -timeout=10 \
		-max_len=$(fuzz_max_len_$*) -print_final_stats=1 $(FUZZ_FLAGS) \
		|| { echo "fuzz: $* failed: the reproducer is in fuzz/artifacts/$*/" >&2; exit 1; }

# A quick pass (a few thousand executions a target), e.g. before a commit.
FUZZ_SMOKE_RUNS ?= 5000
fuzz-smoke:
	@$(MAKE) --no-print-directory fuzz FUZZ_RUNS=$(FUZZ_SMOKE_RUNS)

# Rebuilds the workbench's page (web/ -> assets/web/app.js, app.css; committed, so that building
# bondsim never needs Node): the npm registry's packages as package-lock.json pins them.
web:
	cd web && npm ci --no-audit --no-fund && npm run build
