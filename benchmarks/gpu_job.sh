#!/usr/bin/env bash
# The GPU measurements issue 9 still lacks, as one job of stages under time caps (docs/PERFORMANCE.md).
#   bash benchmarks/gpu_job.sh run PLAN DIR           # the stages in order; each one's rc and seconds go to DIR/stages.txt
#   bash benchmarks/gpu_job.sh start                  # on a lent host: `run` in its own process session, into /tmp/gj/out
#   bash benchmarks/gpu_job.sh fetch SECONDS [PLAN]   # a later call: wait for it, packing its results into $OUT/gj.tgz
# PLAN follows the device time left after the start: full (the whole 4-seed Square run on Warp at 0.005 s, then
# Square's Warp rows at 8192 envs: about 1,250 s or more), small (the rows, then the MLP's rows again with Warp's
# staged CUDA graphs, --warp-graph-mode WARP_STAGED: below, down to about 550 s for the first). The rows measure
# Warp's raw physics, the env step and the DPPO loop with each denoiser on one card, so the loop's share of the
# raw physics needs no other machine's number. `start` leaves the plan open and the job waits for
# /tmp/gj/plan, which the call after the start writes from the time left then, after it has carried Warp's last
# parts. Every stage needs warp (warp_parts.sh); the Square run also tyro (the wheelhouse's extras, README), and it
# reads runs/demos/square_dt0.005.hdf5 if there (`fetch` hands the job the carried demo files). DRY=1: print the
# stages' commands instead (tests/test_benchmarks.py parses them).
set -uo pipefail
PY=${PYTHON:-python3}
GJ=/tmp/gj

known_plan() {  # known_plan PLAN: fail on a typo, which would otherwise leave the Square run out unsaid
  case $1 in full|small) ;; *) echo "unknown plan '$1' (full or small)" >&2; return 2 ;; esac
}

stage() {  # stage NAME CAP COMMAND...: run COMMAND under a CAP-second timeout, its output in $dir/NAME.log
  local name=$1 cap=$2 start; shift 2
  start=$(date +%s)
  echo "== $name, cap $cap s, from $(date -u +%T)"
  if [ -n "${DRY:-}" ]; then echo "$*"; else timeout "$cap" "$@" > "$dir/$name.log" 2>&1; fi
  echo "$name rc=$? s=$(( $(date +%s) - start ))" | tee -a "$dir/stages.txt"
}

run() {  # run PLAN DIR (PLAN empty: wait for $GJ/plan)
  local plan=$1 missing
  [ -z "$plan" ] || known_plan "$plan" || return
  dir=$2; mkdir -p "$dir"
  local square=(experiments/square_dppo.py --seeds 4 --impl warp --timestep 0.005 --no-progress)
  for _ in $(seq 90); do [ -n "$plan" ] && break; plan=$(cat "$GJ/plan" 2>/dev/null); sleep 2; done
  echo "plan: ${plan:=small}"; known_plan "$plan" || plan=small
  if missing=$(needs warp); then
    if [ "$plan" = full ]; then
      if missing=$(needs tyro); then stage square_full 1150 "$PY" "${square[@]}" --eval-every 30 --out "$dir/square_full"
      else echo "cannot import $missing: the Square run is left out"; fi
    fi
    local rows=(benchmarks/run.py --tasks square --envs 8192 --impl warp --timestep 0.005 --skip pretrain)
    stage square_warp_8k 450 "$PY" "${rows[@]}" --out "$dir/square_warp_8k.json"
    # the MLP's rows again with Warp's staged graphs: whether fixed staging buffers make the Warp loop faster
    if [ "$plan" = small ]; then stage square_warp_8k_staged 300 "$PY" "${rows[@]}" --denoisers mlp \
      --warp-graph-mode WARP_STAGED --out "$dir/square_warp_8k_staged.json"; fi
  else echo "cannot import $missing: every stage runs on MuJoCo Warp, so none ran"; fi
  date -u +%T > "$dir/done"
}

needs() {  # needs MODULE...: succeed if $PY imports them all, else print the ones it lacks and fail
  local module lacking=()
  for module in "$@"; do "$PY" -c "import $module" 2>/dev/null || lacking+=("$module"); done
  [ ${#lacking[@]} -eq 0 ] || { echo "${lacking[*]}"; return 1; }
}

start() {  # a copy of the repo that later calls' transfers leave alone, the job started on it
  rm -rf "$GJ" && mkdir -p "$GJ/repo" "$GJ/out"
  tar --exclude=./.wx --exclude=./.whl --exclude=./.venv --exclude=./.git --exclude=./runs -cf - . | tar -xf - -C "$GJ/repo"
  date +%s > "$GJ/t0"
  nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee "$GJ/out/gpu.txt"
  # said at once, while the plan can still change: a wheelhouse built without the README's extras lacks tyro
  missing=$(PYTHONPATH="/tmp/site:$GJ/repo" needs tyro sajax) || echo "cannot import $missing: the Square run would fail"
  (cd "$GJ/repo" && PYTHONPATH="/tmp/site:$GJ/repo" setsid nohup bash benchmarks/gpu_job.sh run "" "$GJ/out" \
    > "$GJ/out/job.log" 2>&1 < /dev/null &)
  sleep 5; cat "$GJ/out/job.log"
}

pack() {  # the small result files and the logs' tails, into $OUT/gj.tgz (replaced whole, so a cut call leaves a good one)
  rm -rf "$GJ/pack" && mkdir -p "$GJ/pack"
  (cd "$GJ/out" && find . -type f \( -name '*.json' -o -name '*.md' -o -name '*.csv' -o -name '*.txt' \) -size -5M \
    -exec cp --parents {} "$GJ/pack/" \;)
  for log in "$GJ"/out/*.log; do [ -f "$log" ] && tail -c 100000 "$log" > "$GJ/pack/$(basename "$log")"; done
  tar -czf "$OUT/gj.tgz.part" -C "$GJ/pack" . && mv "$OUT/gj.tgz.part" "$OUT/gj.tgz"
}

fetch() {  # fetch SECONDS [PLAN]
  local limit=$1 since; since=$(date +%s)
  if [ -n "${2:-}" ]; then known_plan "$2" || return; echo "$2" > "$GJ/plan"; fi
  ls runs/demos/*.hdf5 > /dev/null 2>&1 && mkdir -p "$GJ/repo/runs/demos" && cp -n runs/demos/*.hdf5 "$GJ/repo/runs/demos/"
  while pack && [ ! -f "$GJ/out/done" ] && (( $(date +%s) - since < limit )); do sleep 15; done
  echo "$(( $(date +%s) - $(cat "$GJ/t0") )) s since the start"; cat "$GJ/out/stages.txt" 2>/dev/null
  for log in "$GJ"/out/*.log; do echo "--- $log"; tail -c 600 "$log" | tr '\r' '\n' | tail -4; done
}

case "${1:-}" in
  run) run "${2:-}" "${3:?usage: $0 run PLAN DIR}" ;;
  start) start ;;
  fetch) fetch "${2:?usage: $0 fetch SECONDS [PLAN]}" "${3:-}" ;;
  *) echo "usage: $0 run PLAN DIR | start | fetch SECONDS [PLAN]" >&2; exit 2 ;;
esac
