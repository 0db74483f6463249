# The two commands of the README: `make run` and `make test`. Everything installs into .venv.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install test test-unit smoke run bench bench-gpu clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[dev]"
	touch $(STAMP)

# Compiling dominates the suite and mostly keeps one core busy, so it runs in two pytest workers (one per CI
# core): 11-14 min from an empty compilation cache on the 2-core CPU (2026-12-24, 201 tests; 12 min 43 s in .ci/run
# on a fresh clone with Warp's kernel cache, ~/.cache/warp, empty too, as on a fresh machine: tests/test_backends.py
# then compiles Warp's CPU kernels, about a minute);
# --dist loadfile keeps a file's shared fixtures on one worker, and --no-loadscope-reorder hands the files out
# longest first (tests/conftest.py orders them). --durations lists the slowest tests, where time goes.
TEST_WORKERS ?= 2
PYTEST := $(PY) -m pytest -q tests -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder --durations=25

# Lift's and the kitchen's end-to-end runs (marked extended, with the kitchen's physics tests) go through the pipeline
# that Square's covers: only make smoke runs them (the kitchen's 46 min on the idle 2-core CPU).
test: install
	$(PYTEST) -m "not extended"

test-unit: install
	$(PYTEST) -m "not slow and not extended"

smoke: install
	$(PYTEST) -m "slow or extended"

# The default experiment: SpeedAug vs No-Accel on the 2-D maze, CPU-sized (about 9 min on 2 cores, install included).
RUN_OUT ?= runs/maze-$(shell date +%Y%m%d-%H%M%S)
run: install
	$(PY) experiments/maze_dppo.py --method speedaug noaccel --seeds 2 --iterations 50 --eval-every 10 --out $(RUN_OUT)

# CPU: the XLA fusion-flag benchmark and CPU-sized throughput tables (the maze whole, the robot scenes' env
# step and raw physics: their DPPO loop at a CPU size says nothing); GPU hosts: make bench-gpu.
bench: install
	$(PY) benchmarks/cpu_fusion_flag.py
	$(PY) benchmarks/run.py --tasks maze --envs 64 --denoisers mlp --out runs/bench_cpu.json
	$(PY) benchmarks/run.py --tasks lift can square --envs 16 --skip dppo pretrain --out runs/bench_cpu_robots.json

bench-gpu:
	python3 benchmarks/run.py --out runs/bench_gpu.json

clean:
	rm -rf $(VENV) runs .pytest_cache
