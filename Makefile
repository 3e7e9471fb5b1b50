# The README's two commands: `make demo` (the main job on a shipped model) and `make test`
# (the whole suite). Both install missing build dependencies first (scripts/deps.sh).

CARGO ?= cargo
MODEL ?= models/clipper.json

.PHONY: deps demo test build docs

deps:
	@scripts/deps.sh

build: deps
	$(CARGO) build --release --locked

demo: build
	./target/release/bondsim check $(MODEL)
	./target/release/bondsim run $(MODEL)

# Release build: the solver reference runs are slow unoptimised.
test: deps
	$(CARGO) test --release --locked

# Regenerates docs/components.md and docs/errors.md from the registry.
docs: build
	./target/release/bondsim docs components > docs/components.md
	./target/release/bondsim docs errors > docs/errors.md
