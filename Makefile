# Every target uses the virtual environment in .venv, made by `make install`.
VENV   := .venv
PY     := $(VENV)/bin/python
ENV    ?= pointmass
ARGS   ?=
# Optional dependency groups: EXTRAS=test,cuda13 installs jax with CUDA for an NVIDIA GPU.
EXTRAS ?= test
# Compiled XLA programs are cached outside the clone, so a second run skips the compiles.
export JAX_COMPILATION_CACHE_DIR ?= $(HOME)/.cache/composer/jax

.PHONY: install train skills test bench reproduce ablations clean

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -e '.[$(EXTRAS)]'
	touch $@

train: install  ## make train ENV=pointmass ARGS="train.seeds=5"
	$(PY) -m composer train --env $(ENV) $(ARGS)

skills: install  ## retrain and save a scene's skills
	$(PY) -m composer skills --env $(ENV) $(ARGS)

test: install
	$(PY) -m pytest tests -q $(ARGS)

bench: install  ## scene and training throughput, JSON and tables under results/ (GPU sizes; ARGS=--quick on a CPU)
	$(PY) -m composer.bench $(ARGS)
	$(PY) -m experiments.bench $(ARGS)
	$(PY) -m experiments.bench_scaling $(ARGS)

reproduce: install  ## the paper experiment for ENV, JSON and table under results/
	$(PY) -m experiments.reproduce --env $(ENV) $(ARGS)

ablations: install  ## the paper's ablation study on ENV, to results/<ENV>_ablations.{json,md}
	$(PY) -m experiments.ablations --env $(ENV) $(ARGS)

clean:
	rm -rf runs .pytest_cache
