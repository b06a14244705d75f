# Every target creates the environment when it is missing; nothing else need be installed.
VENV   ?= .venv
PYTHON ?= python3
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
comma  := ,
export PATH := $(abspath $(VENV))/bin:$(PATH)

.PHONY: demo test test-fast scenes animation bench bench-quick accuracy robustness docs docs-images mutants clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/shadeline render scenes/default.toml -o demo.png --stats
	@echo "wrote demo.png"

test: $(STAMP)
	$(PY) -m pytest tests -q
	@if [ -d ../shared/contract ]; then $(PY) -m pytest ../shared/contract -q; \
	else echo "no ../shared/contract here: contract tests skipped"; fi

# While iterating: the suite without the slow sweeps and process tests (marked slow).
test-fast: $(STAMP)
	$(PY) -m pytest tests -q -m "not slow"

scenes: $(STAMP)
	@mkdir -p out/scenes
	@for s in scenes/*.toml; do \
	  n=$$(basename $$s .toml); \
	  $(VENV)/bin/shadeline render $$s -o out/scenes/$$n.png --frames 1 -q || exit 1; \
	  echo "out/scenes/$$n.png"; \
	done

# An animation: scenes/turntable.toml's 48 frames, rendered in one process into out/animation/.
animation: $(STAMP)
	@mkdir -p out/animation
	$(VENV)/bin/shadeline render scenes/turntable.toml -o 'out/animation/turntable_####.png'
	@echo "wrote out/animation/turntable_0001.png ... turntable_0048.png"

# The benchmarks (docs/BENCHMARKS.md): each writes bench/NAME.json, then bench/report.py prints
# issue 8's targets and regenerates docs/BENCHMARKS.md from the JSON. bench-quick: smaller
# runs into bench/NAME-quick.json, for development. moderngl (the OpenGL peer) is installed
# when the package index has it; without it the GL columns say why they are empty.
BENCH_STAMP := $(VENV)/.bench-stamp
$(BENCH_STAMP): $(STAMP)
	@$(PY) -c "import moderngl" 2>/dev/null || $(PY) -m pip install -q moderngl \
	  || echo "moderngl not installed: the OpenGL columns will be empty"
	@touch $(BENCH_STAMP)

bench: $(BENCH_STAMP)
	$(PY) bench/bench_render.py
	$(PY) bench/bench_compile.py
	$(PY) bench/bench_effects.py
	$(PY) bench/bench_mesh.py
	$(PY) bench/bench_write.py
	$(PY) bench/bench_bands.py
	$(PY) bench/bench_batch.py
	$(PY) bench/bench_spectral.py
	$(PY) bench/report.py

bench-quick: $(BENCH_STAMP)
	$(PY) bench/bench_render.py --quick
	$(PY) bench/bench_compile.py --quick
	$(PY) bench/bench_effects.py --quick
	$(PY) bench/bench_write.py --quick
	$(PY) bench/bench_bands.py --quick
	$(PY) bench/bench_batch.py --quick
	$(PY) bench/bench_spectral.py --quick
	$(PY) bench/report.py --quick

# The studies of docs/ACCURACY.md (docs/accuracy/), then the page rendered from them.
accuracy: $(STAMP)
	$(PY) bench/accuracy.py
	$(PY) bench/report_accuracy.py

# The figures of docs/ROBUSTNESS.md: the tests it names under the CI profile, sweeps of their
# generators and the errors they bound, into docs/robustness.json (minutes); then the page.
robustness: $(STAMP)
	$(PY) bench/robustness.py
	$(PY) bench/report_robustness.py

# Every generated section of docs/ from the committed JSON, measuring nothing
# (bench/sections.py: the markers, and how to add a section).
docs: $(STAMP)
	$(PY) bench/docs.py

# Every picture of README.md and docs/images/, each from one shadeline command (the
# docs/accuracy/ plots come from `make accuracy`); tests/test_docs.py re-runs these commands
# and compares. Run after changing a scene or what the renderer draws.
docs-images: $(STAMP)
	$(VENV)/bin/shadeline render scenes/shading_modes.toml -o docs/images/shading_modes.jpg -q
	$(VENV)/bin/shadeline render scenes/effects.toml -o docs/images/effects.jpg -q
	$(VENV)/bin/shadeline render scenes/brushed_disc.toml -o docs/images/anisotropy.jpg -q
	$(VENV)/bin/shadeline render scenes/light_profiles.toml -o docs/images/light_profiles.jpg -q
	$(VENV)/bin/shadeline render scenes/gold.toml -o docs/images/gold.jpg -q
	$(VENV)/bin/shadeline render scenes/mirrors.toml -o docs/images/mirrors.jpg -q

# The suite against each small wrong change of bench/mutants.toml (ONLY=id,id for a few).
mutants: $(STAMP)
	$(PY) bench/mutants.py $(subst $(comma), ,$(ONLY))

clean:
	rm -rf out demo.png .pytest_cache .hypothesis
