# One entry point for set-up, demo, tests and benchmarks. Every target creates the venv if needed.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
# python3.12 may be a pyenv shim that refuses to run when 3.12 is not the active version: probe real interpreters.
PYTHON312 ?= $(shell for p in python3.12 $$HOME/.pyenv/versions/3.12*/bin/python3.12 /usr/local/bin/python3.12 /usr/bin/python3.12; do \
	$$p -c 'import sys; assert sys.version_info[:2] == (3, 12)' >/dev/null 2>&1 && { echo $$p; break; }; done)
STAMP := $(VENV)/.installed

.PHONY: install sysdeps demo quickstart cpu-recipe study report test test-slow test-all perf perf-vggt perf-sim perf-train perf-eval perf-canonical data-tabletop vggt-tabletop-data vggt-tabletop vggt-tabletop-mixed-data vggt-tabletop-mixed vggt-tabletop-mixed-ft vggt-tabletop-eq1 clean

# MuJoCo renders headless through EGL (Mesa's llvmpipe on CPU-only machines, the driver on GPUs);
# FFmpeg's libraries let torchcodec load (LeRobot's video datasets decode fast; no traceback on import).
SYSDEPS := libegl1 libegl-mesa0 libgl1-mesa-dri ffmpeg
sysdeps:
	@{ ldconfig -p | grep -q 'libEGL_mesa\|libEGL_nvidia' && ldconfig -p | grep -q 'libavutil'; } || { \
	  if command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ]; then \
	    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(SYSDEPS); } \
	      || echo "warning: could not install $(SYSDEPS); MuJoCo rendering will fail"; \
	  else echo "warning: MuJoCo's headless rendering needs EGL and torchcodec FFmpeg: sudo apt-get install $(SYSDEPS)"; fi; }

$(STAMP): pyproject.toml plugins/lerobot_policy_argus/pyproject.toml | sysdeps
	@if [ -z "$(PYTHON312)" ]; then echo "error: python3.12 not found (install Python 3.12 or set PYTHON312=/path/to/python3.12)"; exit 1; fi
	@test -x $(PY) || $(PYTHON312) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[all,dev]' -e plugins/lerobot_policy_argus
	@touch $(STAMP)

install: $(STAMP)

## The main job: the ARGUS layer on an analytic tabletop; writes PNGs and prints PSNR.
demo: $(STAMP)
	$(PY) -m argus.demo out=outputs/demo

## The default test suite (slow tests excluded; see pyproject's markers), on every core (pytest-xdist).
test: $(STAMP)
	$(PY) -m pytest -q -n auto

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

test-all: $(STAMP)
	$(PY) -m pytest -q -m ''

perf: $(STAMP)
	$(PY) perf/render.py

perf-vggt: $(STAMP)
	$(PY) perf/vggt.py

perf-sim: $(STAMP)
	$(PY) perf/sim.py

perf-train: $(STAMP)
	$(PY) perf/train.py

perf-eval: $(STAMP)
	$(PY) perf/eval.py

perf-canonical: $(STAMP)
	$(PY) perf/canonical.py

## 100 diverse-regime demonstrations per task (about 3 minutes each on 2 cores).
data-tabletop: $(STAMP)
	$(PY) -m argus_bench.generate task=pick_place regime=diverse episodes=100 root=data/tabletop_pick_place_diverse
	$(PY) -m argus_bench.generate task=stack regime=diverse episodes=100 root=data/tabletop_stack_diverse

## The training quick-start: a small dataset, a short DP + ARGUS run, its closed-loop evaluation.
quickstart: $(STAMP)
	$(PY) -m argus_bench.generate task=pick_place regime=fixed episodes=10 root=data/tabletop_pick_place_fixed image_size=64
	$(PY) train.py experiment=smoke dataset=tabletop dataset.regime=fixed dataset.root=data/tabletop_pick_place_fixed preprocess=argus steps=200 hydra.run.dir=outputs/quickstart
	$(PY) eval.py checkpoint=outputs/quickstart/checkpoints/last.pt env.episodes_per_region=2

## The CPU recipe (docs/cpu_recipe.md): DP + ARGUS that learns pick_place on 2 cores (30-45 min), then its evaluation.
cpu-recipe: $(STAMP)
	$(PY) train.py experiment=cpu preprocess=argus hydra.run.dir=outputs/cpu_argus
	$(PY) eval.py checkpoint=outputs/cpu_argus/checkpoints/last.pt env.regions=[a] env.episodes_per_region=10 env.seed=0 hydra.run.dir=outputs/cpu_argus/eval

## RGB-only ARGUS: a small VGGT trained from scratch on the benchmark's diverse demonstrations of both tasks, their
## camera pair re-drawn every 4 frames (about 10 min of data, 55-70 min for 8,000 steps on 2 cores), copied to
## checkpoints/vggt_bench (the committed one; make vggt-tabletop-eq1), and its canonical views from RGB alone compared
## with those from sensor depth (results/vggt_bench/canonical_repose.json). The first model (one pair per
## demonstration): vggt_experiment=bench, results/vggt_bench/canonical.json.
VGGT_DATA = regime=diverse image_size=64 repose_every=4
vggt-tabletop-data: $(STAMP)
	$(PY) -m argus_bench.generate task=pick_place episodes=800 root=data/vggt_pick_place_diverse_repose4_cpu64 $(VGGT_DATA)
	$(PY) -m argus_bench.generate task=stack episodes=200 root=data/vggt_stack_diverse_repose4_cpu64 $(VGGT_DATA)

## $(call vggt-bench-model,<vggt_experiment>): train it (resumable: run again to go on), copy its export to
## checkpoints/vggt_<experiment>/, and compare its canonical views with sensor depth's
## (results/vggt_bench/canonical_<experiment without bench_>.json, docs/vggt_<experiment>.png).
define vggt-bench-model
$(PY) -m training.vggt.train vggt_experiment=$(1) resume=true
rm -rf checkpoints/vggt_$(1) && mkdir -p checkpoints && cp -r outputs/vggt_$(1)/export checkpoints/vggt_$(1)
$(PY) -m study reconstruction weights=checkpoints/vggt_$(1) out=results/vggt_bench/canonical_$(patsubst bench_%,%,$(1)).json figure=docs/vggt_$(1).png
endef

## The benchmark VGGT, calibration-conditioned (the known cameras through a zero-initialised adapter; depth in
## units of the known baseline): checkpoints/vggt_bench_calib/. Resumable: run it again to go on.
vggt-tabletop: vggt-tabletop-data
	$(call vggt-bench-model,bench_calib)

## Region-sized camera pairs anywhere on the band (about 11 min), for the calibrated model trained on both kinds of pair.
vggt-tabletop-mixed-data: vggt-tabletop-data
	$(PY) -m argus_bench.generate task=pick_place episodes=800 root=data/vggt_pick_place_local_repose4_cpu64 $(VGGT_DATA) repose_pairs=local
	$(PY) -m argus_bench.generate task=stack episodes=200 root=data/vggt_stack_local_repose4_cpu64 $(VGGT_DATA) repose_pairs=local

## The calibrated benchmark VGGT on band + region-sized pairs (73 min on 1 core): checkpoints/vggt_bench_calib_mixed,
## results/vggt_bench/canonical_calib_mixed.json; the study row dp_argus_vggt_calib_mixed uses it.
vggt-tabletop-mixed: vggt-tabletop-mixed-data
	$(call vggt-bench-model,bench_calib_mixed)

## The same, warm-started from the committed equation-1 model (4000 steps, 26 min on 1 core): its depth shape stays
## (0.055 AbsRel at each view's best scale), its scale does not improve; results/vggt_bench/canonical_calib_mixed_ft.json.
vggt-tabletop-mixed-ft: vggt-tabletop-mixed-data
	$(call vggt-bench-model,bench_calib_mixed_ft)

## The committed equation-1 model (checkpoints/vggt_bench/, which committed results name), as it was trained.
vggt-tabletop-eq1: vggt-tabletop-data
	$(PY) -m training.vggt.train vggt_experiment=bench_repose resume=true
	rm -rf checkpoints/vggt_bench && mkdir -p checkpoints && cp -r outputs/vggt_bench_repose/export checkpoints/vggt_bench
	$(PY) -m study reconstruction weights=checkpoints/vggt_bench

## The viewpoint study (docs/results.md): every missing cell of the grid trained with experiment=cpu and evaluated
## in the five regions (results/<task>/<regime>/<method>/seed<S>.json, commit them), then the tables and chart.
STUDY ?= jobs=2
study: $(STAMP)
	$(PY) -m study run $(STUDY)
	$(PY) -m study report

report: $(STAMP)
	$(PY) -m study report

clean:
	rm -rf outputs multirun .pytest_cache
