# Every target creates the environment when it is missing; nothing else need be installed.
VENV   ?= .venv
PYTHON ?= python3
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
comma  := ,
export PATH := $(abspath $(VENV))/bin:$(PATH)

.PHONY: demo test scenes bench accuracy mutants clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test,bench]'
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/shadeline render scenes/default.toml -o demo.png --stats
	@echo "wrote demo.png"

test: $(STAMP)
	$(PY) -m pytest tests -q
	@if [ -d ../shared/contract ]; then $(PY) -m pytest ../shared/contract -q; \
	else echo "no ../shared/contract here: contract tests skipped"; fi

scenes: $(STAMP)
	@mkdir -p out/scenes
	@for s in scenes/*.toml; do \
	  n=$$(basename $$s .toml); \
	  $(VENV)/bin/shadeline render $$s -o out/scenes/$$n.png -q || exit 1; \
	  echo "out/scenes/$$n.png"; \
	done

bench: $(STAMP)
	$(PY) bench/bench_render.py
	$(PY) bench/bench_effects.py

accuracy: $(STAMP)
	$(PY) bench/accuracy.py

# The suite against each small wrong change of bench/mutants.toml (ONLY=id,id for a few).
mutants: $(STAMP)
	$(PY) bench/mutants.py $(subst $(comma), ,$(ONLY))

clean:
	rm -rf out demo.png .pytest_cache .hypothesis
