# The README's two commands: `make demo` (the main job on a shipped model) and `make test`
# (the whole suite). Both install missing build dependencies first (scripts/deps.sh).

CARGO ?= cargo

.PHONY: deps demo test explore build docs figures

deps:
	@scripts/deps.sh

build: deps
	$(CARGO) build --release --locked

# The study's headline: the chapter 5 clipper with and without springs at 100 Hz (the supply
# voltage found for each), the power of each and the saving.
demo: build
	./target/release/bondsim run models/clipper/ch5.json --analysis at_f

# Release build: the solver reference runs are slow unoptimised. The property tests' seed is
# fixed so that every run, and CI, tries the same cases: a red suite always means a change.
test: deps
	PROPTEST_RNG_SEED=$${PROPTEST_RNG_SEED:-20261213} $(CARGO) test --release --locked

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
