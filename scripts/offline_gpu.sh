#!/bin/bash
# The GPU benchmarks (README "Benchmarks") on a CUDA host that has Python 3.12 with JAX but no
# package index, reached only by copies of at most 64 MiB.
#
#   scripts/offline_gpu.sh stage       here, with PyPI: the wheels the host lacks, at the versions
#                                      installed here, into .gpu1/ and .gpu2/ (git-ignored, each
#                                      under 62 MiB), with the trials bench_backends.py times and
#                                      the pybullet wheel's objects, and the object cache into
#                                      .gpu3/
#   scripts/offline_gpu.sh host [LOGS] there, next, with .gpu2/ copied over: installs its wheels
#                                      and the pybullet wheel's objects into /tmp/site, keeps its
#                                      part of warp and its trials in /tmp/gpu-parts, and times
#                                      what needs no GPU: bench_host.py (rendering, planning and
#                                      IK in the host's processes) and the cpu backend on the
#                                      host's cores (bench_backends.py; not with HOST_BENCH=0, on
#                                      a fresh machine after a lost one); with JAX_PARITY=N,
#                                      `run --reps N` through MJX's JAX path on the GPU (no warp
#                                      needed) and the cpu backend, compared row by row; with
#                                      COLD=SET (e.g. pybullet:60), that object set's cold
#                                      preparation on the host's cores (bench_objects.py, a fresh
#                                      cache)
#   scripts/offline_gpu.sh bench [LOGS] there, next, with .gpu1/ copied over: installs warp, then
#                                      bench_pinned_sync.py (not with PINNED=0: whether a
#                                      pinned allocation, free or pageable copy waits for the
#                                      GPU), a warm-up run (Warp builds its kernels), a 10,020-row
#                                      `graspeval run --backend mjx` for each flag set in
#                                      RUN_FLAGS ("defaults;--mjx-chunk 1024 --mjx-streams 8"
#                                      runs two; default "defaults"; "--mjx-pool 0" the chunks
#                                      before the pool), a 4-point sweep (SWEEP=1; its
#                                      output, manifest and rows in sweep4.tar),
#                                      bench_padded.py (PADDED=1), bench_backends.py (not
#                                      with BACKENDS=0) and, with PARITY=N, `run --reps N` through
#                                      both backends here, compared row by row
#   scripts/offline_gpu.sh warp [LOGS] there, with .gpu1/ copied over: only bench's install of
#                                      warp, for a dataset call without the warm-up
#   scripts/offline_gpu.sh save-kernels [LOGS] there, after bench, in a call of its own (a call
#                                      brings back 8 files): the Warp kernels bench built, into
#                                      LOGS as warp-kernels.tar.xz.NN (15 MB parts); copy them
#                                      into .gpu4/ here
#   scripts/offline_gpu.sh kernels [LOGS] there, first, with .gpu4/ copied over: numba (which
#                                      stage put there: the view's compiled loops need it, and
#                                      .gpu2/ has no room) and those kernels installed, so the
#                                      warm-up skips its kernel build (165 s on an H200; H100
#                                      and H200 are both sm_90)
#   scripts/offline_gpu.sh baseline COMMIT here: that commit's tree (`git archive`) into .gpu6/
#                                      (git-ignored, ~2.5 MB), to time against on one machine
#   scripts/offline_gpu.sh baseline-run [LOGS] there, after bench, in a call of its own with
#                                      .gpu6/ copied over: bench's 10,020-row run with that
#                                      tree's code (baseline10k.*), so two codes are timed on one
#                                      host (hosts of one kind differ by up to 2.5x in planning)
#   scripts/offline_gpu.sh ab [LOGS]   there, after bench, with .gpu6/ copied over: ROUNDS (2)
#                                      rounds of that run with this tree's code, then .gpu6/'s,
#                                      interleaved (one host drifted 40 % within minutes), the
#                                      runs' files in LOGS/ab.tar
#   scripts/offline_gpu.sh flags [LOGS] there, after bench: ROUNDS (1) rounds of bench's
#                                      10,020-row run with each flag set of RUN_FLAGS (as bench
#                                      reads them), interleaved, this tree's code; the runs'
#                                      files in LOGS/flags.tar
#   scripts/offline_gpu.sh both [LOGS] there, after bench, in a call of its own: PARITY (334)
#                                      reps through both backends on this host (the same
#                                      trials, each run's wall and manifest, `graspeval compare`
#                                      of their rows), the files in LOGS/parity.tar
#   scripts/offline_gpu.sh dataset [LOGS] there, last, with .gpu3/ copied over: this machine's
#                                      object cache (the hulls and poses of the pybullet wheel's
#                                      1,000 objects, so the run finds it warm), then `graspeval
#                                      run --backend mjx --objects pybullet:all --poses 1
#                                      --reps 10` (DATASET_REPS, DATASET_FLAGS: see dataset())
#
# Each timed program is stopped after RUN_TIMEOUT (240) s; logs and manifests go to LOGS ($OUT).
# Called again on the same machine, a step skips the install and the warm-up, so a machine taken
# back mid-call loses one call's figures only, and the first call's figures need no GPU run.
# stage fills .gpu3/ from the object cache as it is: prepare the objects first
# (`python scripts/bench_objects.py --objects pybullet:all`).
#
# warp-lang (149 MB) travels without its CPU compiler (warp-clang.so: a GPU host compiles with
# NVRTC) or examples, xz-compressed: 79 MB, so two copies carry everything.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
parts=/tmp/gpu-parts  # what host keeps for bench: its part of warp, the prepared trials
site=/tmp/site  # where host installs the wheels and bench warp
export WARP_CACHE_PATH=/tmp/warp-kernels  # the kernels bench builds, carried back by it

pins() {  # NAME==VERSION of each package named, as installed here
  python3 - "$@" <<'PY'
import importlib.metadata as m, sys
for name in sys.argv[1:]:
    try:
        print(f"{name}=={m.version(name)}")
    except m.PackageNotFoundError:
        sys.exit(f'{name} is not installed here: pip install -e ".[dev]" first')
PY
}

stage() {
  local tmp wheels
  # not mujoco-studio-wasm (2.4 MB, a browser's viewer): with it .gpu2/ and the tree passed 64 MiB
  wheels=$(pins mujoco mujoco-core mujoco-studio mujoco-mjx warp-lang numba llvmlite mink \
    qpsolvers daqp trimesh rtree coacd optuna alembic sqlalchemy mako colorlog glfw pyopengl \
    websockets)
  tmp=$(mktemp -d)
  local platforms=()
  for tag in manylinux{1,2014} manylinux_2_{17,24,27,28,31,34,35}; do
    platforms+=(--platform "${tag}_x86_64")
  done
  python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
    --implementation cp "${platforms[@]}" -d "$tmp/wheels" $wheels  # one word a pin
  mkdir -p "$tmp/warp"
  (cd "$tmp/warp" && unzip -q "$tmp"/wheels/warp_lang-*.whl && rm -rf warp/bin/warp-clang.so \
    warp/examples warp/tests)
  rm "$tmp"/wheels/warp_lang-*.whl
  tar -C "$tmp/warp" -cf - . | xz -T0 -9 >"$tmp/warp.tar.xz"
  # numba's llvmlite (a 60 MB wheel, 178 MB unpacked) travels xz-compressed (39 MB) in .gpu4/,
  # beside the Warp kernels, since .gpu2/ is full
  mkdir -p "$tmp/llvmlite" .gpu4
  (cd "$tmp/llvmlite" && unzip -q "$tmp"/wheels/llvmlite-*.whl)
  rm -f .gpu4/llvmlite.tar.xz .gpu4/numba-*.whl
  tar -C "$tmp/llvmlite" -cf - . | xz -T0 -9 >.gpu4/llvmlite.tar.xz
  mv "$tmp"/wheels/numba-*.whl .gpu4/
  rm "$tmp"/wheels/llvmlite-*.whl
  rm -rf .gpu1 .gpu2 .gpu3
  mkdir -p .gpu1 .gpu2/deb .gpu3
  for d in .gpu1 .gpu2 .gpu3 .gpu4; do
    grep -qx "/$d/" .git/info/exclude 2>/dev/null || echo "/$d/" >>.git/info/exclude
  done
  split -b 62000000 -d "$tmp/warp.tar.xz" "$tmp/warp.tar.xz."
  mv "$tmp/warp.tar.xz.00" .gpu1/
  mv "$tmp"/warp.tar.xz.0[1-9] "$tmp"/wheels/*.whl .gpu2/
  # EGL for MuJoCo's depth rendering: the CUDA image has the driver but not these loaders
  local apt=(-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists="$tmp/lists")
  mkdir -p "$tmp/lists/partial"
  apt-get "${apt[@]}" update >/dev/null
  (cd .gpu2/deb && apt-get "${apt[@]}" download libegl1 libglvnd0 libopengl0 libgl1 libglx0 \
    libgles2 2>/dev/null)
  MUJOCO_GL=egl python3 scripts/bench_backends.py --prepare .gpu2/tube
  local data cache
  data=$(python3 -c "import pybullet_data; print(pybullet_data.getDataPath())")
  tar -C "$data/.." -cf - pybullet_data/__init__.py pybullet_data/random_urdfs \
    | xz -T0 -6 >.gpu2/pybullet_data.tar.xz  # the wheel's objects, without its 100 MB rest
  cache=${GRASPEVAL_CACHE:-$HOME/.cache/graspeval}
  tar -C "$cache" -cf .gpu3/cache.tar hulls poses
  rm -rf "$tmp"
  du -sh .gpu1 .gpu2 .gpu3 .gpu4
}

begin() {  # for host and bench: the logs folder, the time limit, the workers, the environment
  logs=${1:-${OUT:-gpu-logs}} start=$SECONDS
  # A run that hangs must not take the whole call (600 s) and the runs after it with it.
  limit=${RUN_TIMEOUT:-240}
  workers=$(($(nproc) - 1))  # a core left to the main process, which drives the backend
  mkdir -p "$logs"
  logs=$(cd "$logs" && pwd)  # baseline-run runs from another folder
  export PYTHONPATH=$site:$root MUJOCO_GL=egl PYTHONUNBUFFERED=1
  compiled "$root"
}

log() { echo "[$(date +%T)] $*" | tee -a "$logs/log.txt"; }

compiled() {  # TREE: our packages byte-compiled on every core, as the site's are (see host): a
  # fresh machine's first run otherwise compiles them in each of its 15 workers
  (cd "$1" && python3 -m compileall -q -j0 eval graspgen mjcf scripts >/dev/null) || true
}

timed() {  # NAME COMMAND...: runs it within the limit, its output in LOGS/NAME.txt, JSON in log.txt
  local name=$1 began=$SECONDS
  shift
  timeout "$limit" "$@" >"$logs/$name.txt" 2>&1 \
    || log "$name failed: $(tail -c 300 "$logs/$name.txt")"
  sed -n '/^{/,$p' "$logs/$name.txt" >>"$logs/log.txt"
  log "$name: $((SECONDS - began)) s"
}

host() {
  begin "$@"
  if [[ ! -e "$site"/.wheels ]]; then
    for deb in .gpu2/deb/*.deb; do dpkg -x "$deb" /; done
    ldconfig
    mkdir -p "$site" "$parts"
    python3 -m pip install -q --no-index --no-deps --no-compile --target "$site" .gpu2/*.whl
    # Compiled on every core at once, as pip would one by one: without it the first run's 15
    # spawned workers each compiled every module they import (the first dataset run on a fresh
    # machine spent 32 s on 1,000 cached objects, a second 4 s).
    python3 -m compileall -q -j0 "$site" >/dev/null || true
    xz -d <.gpu2/pybullet_data.tar.xz | tar -x -C "$site"
    cp -r .gpu2/warp.tar.xz.0[1-9] .gpu2/tube "$parts"/
    touch "$site"/.wheels
    log "wheels installed in $((SECONDS - start)) s:" \
      "$(nvidia-smi --query-gpu=name --format=csv,noheader)"
  fi
  if ! python3 -c 'import numba' 2>/dev/null; then
    log "numba is not installed: run 'scripts/offline_gpu.sh kernels' first, .gpu4/ copied over"
    exit 1
  fi
  log "views drawn by: $(python3 -c 'from eval.trial.offscreen import renderer; print(renderer())' \
    2>&1 | tail -1)"
  if [[ ${HOST_BENCH:-1} != 0 ]]; then
    timed bench_host python3 scripts/bench_host.py --reps 334 --workers "$workers"
    timed bench_cpu python3 scripts/bench_backends.py --run "$parts/tube" --impls none \
      --steps 1792 --cpu-trials 1024
  fi
  # MJX's JAX path needs no warp: the one GPU figure a single call with .gpu2/ can give
  [[ ${JAX_PARITY:-0} == 0 ]] || parity jax "$JAX_PARITY"
  if [[ -n ${COLD:-} ]]; then
    rm -rf /tmp/cold-cache
    timed cold python3 scripts/bench_objects.py --objects "$COLD" --workers "$workers" \
      --cache /tmp/cold-cache
  fi
  log "host done in $((SECONDS - start)) s"
}

parity() {  # IMPL REPS: the same `run --reps REPS` through mjx (IMPL) and cpu on this one host
  local impl=$1 reps=$2 cpu=/tmp/parity_cpu_$2
  run "parity_$impl" --mjx-impl "$impl" --reps "$reps"
  if [[ ! -e $cpu/trials.parquet ]]; then  # one cpu run serves both implementations
    timed "parity_cpu_$reps" python3 "$root/scripts/bench_outside.py" run --backend cpu \
      --workers "$workers" --reps "$reps" --out "$cpu"
    local file
    for file in manifest.json trials.parquet; do
      cp "$cpu/$file" "$logs/parity_cpu_$reps.$file" 2>/dev/null || true
    done
  fi
  timed "parity_compare_$impl" python3 -m eval.cli compare "$cpu" "/tmp/parity_$impl" \
    --json "$logs/parity_compare_$impl.json"
}

both() {  # after bench, in a call of its own: PARITY (334) reps through both backends on this
  # host, the same trials (the mjx run, then the cpu run, each with its manifest, and their
  # comparison), the files in LOGS/parity.tar (a call brings back 8 files)
  begin "$@"
  install_warp
  parity warp "${PARITY:-334}"
  (cd "$logs" && tar --remove-files -cf parity.tar parity_*)
  log "both done in $((SECONDS - start)) s"
}

run() {  # NAME FLAGS...: one `graspeval run --backend mjx`, its manifest and rows kept; afresh
  # (--overwrite): one stopped by RUN_TIMEOUT would otherwise resume, and its time mean nothing;
  # through bench_outside.py, whose JSON (in log.txt) says where the wall outside the run went
  timed "$1" python3 "$root/scripts/bench_outside.py" run --backend mjx --workers "$workers" \
    --out "/tmp/$1" --overwrite "${@:2}"
  local file
  for file in manifest.json trials.parquet; do  # the rows: to compare with a cpu run, row by row
    cp "/tmp/$1/$file" "$logs/$1.$file" 2>/dev/null || true
  done
}

install_warp() {  # with .gpu1/ copied over, after host: MuJoCo Warp into the site folder, once
  if [[ ! -e "$site"/.wheels ]]; then
    log "the wheels are not installed: run 'scripts/offline_gpu.sh host' first, .gpu2/ copied over"
    exit 1
  fi
  if [[ ! -e "$site"/.warp ]]; then
    cat .gpu1/warp.tar.xz.00 "$parts"/warp.tar.xz.0[1-9] | xz -d | tar -x -C "$site"
    python3 -m compileall -q -j0 "$site" >/dev/null || true  # what it added (see host)
    touch "$site"/.warp
    log "warp installed in $((SECONDS - start)) s"
  fi
}

warp() {
  begin "$@"
  install_warp
}

bench() {
  begin "$@"
  install_warp
  [[ ${PINNED:-1} == 0 ]] || timed pinned_sync python3 scripts/bench_pinned_sync.py
  [[ -e /tmp/warmup/manifest.json ]] || run warmup --reps 1
  local flags
  IFS=';' read -ra sets <<<"${RUN_FLAGS:-defaults}"
  for flags in "${sets[@]}"; do
    [[ $flags == defaults ]] && flags=""
    # shellcheck disable=SC2086  # the flags split into words
    run "run10k${flags:+$(echo " $flags" | tr -d '-' | tr ' ' '_')}" --reps 334 $flags
  done
  if [[ ${SWEEP:-0} != 0 ]]; then  # 4 points of 2,520 rows: one pool, one kernel build
    rm -rf /tmp/sweep4  # afresh: a sweep stopped by RUN_TIMEOUT would resume
    timed sweep4 python3 "$root/scripts/bench_outside.py" sweep --backend mjx \
      --workers "$workers" --reps 84 --grid h=0.2,0.25,0.3,0.35 --out /tmp/sweep4
    # its output, manifest and rows in one tar (a call brings back 8 files)
    cp /tmp/sweep4/manifest.json "$logs/sweep4.manifest.json" 2>/dev/null || true
    cp /tmp/sweep4/trials.parquet "$logs/sweep4.trials.parquet" 2>/dev/null || true
    (cd "$logs" && tar -cf sweep4.tar sweep4.* && rm -f sweep4.txt sweep4.*.*)
  fi
  if [[ ${PADDED:-0} != 0 ]]; then
    timed bench_padded python3 scripts/bench_padded.py --worlds 8192 --steps 512
  fi
  if [[ ${BACKENDS:-1} != 0 ]]; then
    timed bench_backends python3 scripts/bench_backends.py --run "$parts/tube" --impls warp \
      --sizes 4096,16384 --steps 1792
  fi
  [[ ${PARITY:-0} == 0 ]] || parity warp "$PARITY"
  log "done in $((SECONDS - start)) s"
}

baseline() {  # COMMIT: its tree into .gpu6/ for baseline-run
  [[ -n ${1:-} ]] || { echo "usage: scripts/offline_gpu.sh baseline COMMIT" >&2; exit 2; }
  rm -rf .gpu6
  mkdir -p .gpu6
  grep -qx "/.gpu6/" .git/info/exclude 2>/dev/null || echo "/.gpu6/" >>.git/info/exclude
  git archive "$1" | tar -x -C .gpu6
  echo "$(git rev-parse --short "$1")" >.gpu6/.commit
  du -sh .gpu6
}

baseline_tree() {  # .gpu6/'s tree into /tmp/baseline-tree, compiled
  rm -rf /tmp/baseline-tree
  cp -r .gpu6 /tmp/baseline-tree
  compiled /tmp/baseline-tree
  log "baseline: $(cat /tmp/baseline-tree/.commit)"
}

baseline_run() {  # with .gpu6/ copied over, after bench: bench's 10,020-row run of that code
  begin "$@"
  install_warp
  baseline_tree
  (cd /tmp/baseline-tree && PYTHONPATH=$site:/tmp/baseline-tree run baseline10k --reps 334)
}

ab() {  # with .gpu6/ copied over, after bench: ROUNDS (2) rounds of bench's 10,020-row run,
  # this tree's code then .gpu6/'s, interleaved on the warm machine; their files in one ab.tar
  # (a call brings back 8 files)
  begin "$@"
  install_warp
  baseline_tree
  local round
  for round in $(seq "${ROUNDS:-2}"); do
    run "ab_new_$round" --reps 334
    (cd /tmp/baseline-tree && PYTHONPATH=$site:/tmp/baseline-tree run "ab_old_$round" --reps 334)
  done
  (cd "$logs" && tar -cf ab.tar ab_* && rm -f ab_*)
  log "ab done in $((SECONDS - start)) s"
}

flags() {  # after bench: ROUNDS (1) rounds of each RUN_FLAGS set, interleaved; files in one tar
  begin "$@"
  install_warp
  local round flags
  IFS=';' read -ra sets <<<"${RUN_FLAGS:-defaults}"
  for round in $(seq "${ROUNDS:-1}"); do
    for flags in "${sets[@]}"; do
      [[ $flags == defaults ]] && flags=""
      # shellcheck disable=SC2086  # the flags split into words
      run "flags_${round}${flags:+$(echo " $flags" | tr -d '-' | tr ' ' '_')}" --reps 334 $flags
    done
  done
  (cd "$logs" && tar -cf flags.tar flags_* && rm -f flags_*)
  log "flags done in $((SECONDS - start)) s"
}

save_kernels() {
  begin "$@"
  tar -C "$WARP_CACHE_PATH" -cf - . | xz -T0 -6 | split -b 15000000 -d - "$logs/warp-kernels.tar.xz."
  log "kernels saved: $(du -cb "$logs"/warp-kernels.tar.xz.* | tail -1 | cut -f1) bytes"
}

kernels() {
  begin "$@"
  if [[ ! -e "$site"/.numba ]]; then
    mkdir -p "$site"
    python3 -m pip install -q --no-index --no-deps --no-compile --target "$site" .gpu4/numba-*.whl
    xz -d <.gpu4/llvmlite.tar.xz | tar -x -C "$site"
    python3 -m compileall -q -j0 "$site/numba" "$site/llvmlite" >/dev/null || true
    touch "$site"/.numba
    log "numba installed in $((SECONDS - start)) s"
  fi
  mkdir -p "$WARP_CACHE_PATH"
  cat .gpu4/warp-kernels.tar.xz.* | xz -d | tar -x -C "$WARP_CACHE_PATH"
  log "kernels installed in $((SECONDS - start)) s: $(du -sh "$WARP_CACHE_PATH" | cut -f1)"
}

dataset() {
  begin "$@"
  if [[ ! -e "$site"/.warp ]]; then
    log "warp is not installed: run 'scripts/offline_gpu.sh host' and 'warp' (or 'bench') first"
    exit 1
  fi
  if [[ ! -e /tmp/gpu-cache ]]; then
    mkdir -p /tmp/gpu-cache
    tar -x -C /tmp/gpu-cache -f .gpu3/cache.tar
    log "the object cache installed in $((SECONDS - start)) s"
  fi
  export GRASPEVAL_CACHE=/tmp/gpu-cache
  # DATASET_REPS=2 (about 4,000 rows) finishes within one call where the 19,980 rows did not,
  # so its manifest shows where the time goes (pool widths, rebuilds, GPU seconds);
  # DATASET_FLAGS tries other settings, e.g. "--mjx-objects-per-structure 100"
  local reps=${DATASET_REPS:-10}
  # shellcheck disable=SC2086  # the flags split into words
  run "dataset_reps$reps" --objects pybullet:all --poses 1 --reps "$reps" ${DATASET_FLAGS:-}
  log "dataset done in $((SECONDS - start)) s"
}

case ${1:-} in
  stage) stage ;;
  host) host "${2:-}" ;;
  warp) warp "${2:-}" ;;
  bench) bench "${2:-}" ;;
  save-kernels) save_kernels "${2:-}" ;;
  kernels) kernels "${2:-}" ;;
  baseline) baseline "${2:-}" ;;
  baseline-run) baseline_run "${2:-}" ;;
  ab) ab "${2:-}" ;;
  flags) flags "${2:-}" ;;
  both) both "${2:-}" ;;
  dataset) dataset "${2:-}" ;;
  *) echo "usage: scripts/offline_gpu.sh stage | host [LOGS] | kernels [LOGS] | warp [LOGS] |" \
       "bench [LOGS] | save-kernels [LOGS] | baseline COMMIT | baseline-run [LOGS] |" \
       "ab [LOGS] | flags [LOGS] | both [LOGS] | dataset [LOGS]" >&2
     exit 2 ;;
esac
