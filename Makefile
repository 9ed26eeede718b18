# Every target uses the virtual environment in .venv, made by `make install`.
VENV   := .venv
PY     := $(VENV)/bin/python
ENV    ?= pointmass
ARGS   ?=
# Optional dependency groups: EXTRAS=test,cuda13 installs jax with CUDA for an NVIDIA GPU.
EXTRAS ?= test
# Compiled XLA programs are cached outside the clone, so a second run skips the compiles.
export JAX_COMPILATION_CACHE_DIR ?= $(HOME)/.cache/composer/jax

# Debian packages beyond Python's: headless rendering for `composer video` (EGL through Mesa on
# a machine without a GPU; NVIDIA's driver brings its own) and the browser that the report's test
# looks at the page with. `make system-deps` installs the missing ones (as root).
SYSTEM_PACKAGES ?= libegl1 libegl-mesa0 libgl1-mesa-dri chromium

.PHONY: install system-deps train skills test test-all report bench reproduce ablations clean

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -e '.[$(EXTRAS)]'
	touch $@

system-deps:  ## the Debian packages above, where missing
	@missing=$$(for p in $(SYSTEM_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" != 0 ]; then echo "missing system packages; run: sudo apt-get install $$missing" >&2; exit 1; fi; \
	  echo "installing $$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	fi

train: install  ## make train ENV=pointmass ARGS="train.seeds=5"
	$(PY) -m composer train --env $(ENV) $(ARGS)

skills: install  ## retrain and save a scene's skills
	$(PY) -m composer skills --env $(ENV) $(ARGS)

# The suite's time is mostly XLA compiles, one core each: two pytest workers (a test file per
# worker, so its module fixtures build once) take about half the time on CI's two cores.
# TEST_WORKERS=0 runs it in this one process.
TEST_WORKERS ?= 2
test: install system-deps  ## the CI suite: every test but those marked slow
	$(PY) -m pytest tests -q -n $(TEST_WORKERS) --dist loadfile -m "not slow" $(ARGS)

test-all: install system-deps  ## every test, the slow ones too (the learning tests, kill -9 anywhere, whole comparisons)
	$(PY) -m pytest tests -q -n $(TEST_WORKERS) --dist loadfile $(ARGS)

report: install  ## make report RUN=runs/<name>: the run's report.html (and its video.gif first, with VIDEO=1)
	$(if $(VIDEO),$(PY) -m composer video $(RUN) &&) $(PY) -m composer report $(RUN)

bench: install  ## scene and training throughput, JSON and tables under results/ (GPU sizes; ARGS=--quick on a CPU)
	$(PY) -m composer.bench $(ARGS)
	$(PY) -m experiments.bench $(ARGS)
	$(PY) -m experiments.bench_scaling $(ARGS)

reproduce: install  ## the paper experiment for ENV, JSON and table under results/
	$(PY) -m experiments.reproduce --env $(ENV) $(ARGS)

ablations: install  ## the paper's ablation study on ENV: Table 1's composite rows and flat SAC (experiments/table1.py)
	$(PY) -m experiments.table1 --env $(ENV) --methods composite,no-attention,no-brnn,no-attention-no-brnn,released,flat $(ARGS)

clean:
	rm -rf runs .pytest_cache
