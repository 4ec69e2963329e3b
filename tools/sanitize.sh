#!/usr/bin/env bash
# `make sanitize`: the C++ library, its GoogleTest suite and the C++ host
# under AddressSanitizer + UndefinedBehaviorSanitizer, the host's threaded
# mode under ThreadSanitizer, and a short libFuzzer run of each file reader.
# Any sanitizer report fails the run (-fno-sanitize-recover=all,
# halt_on_error). Model and skeleton files for the host come from the
# regular Python build (.venv).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
B=build/sanitize
FUZZ_SECONDS=${FUZZ_SECONDS:-60}
export ASAN_OPTIONS=halt_on_error=1:detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
export TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1
# OpenBLAS is not instrumented: its own worker threads stay out of the
# ThreadSanitizer run (the threads under test are the solver's).
export OPENBLAS_NUM_THREADS=1

build() {  # name sanitizers [extra cmake args]
  local name=$1 san=$2
  shift 2
  cmake -S . -B "$B/$name" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGPLVM_IK_SANITIZE="$san" "$@" > "$B/$name.log"
  cmake --build "$B/$name" -j2 >> "$B/$name.log"
  rm -rf "$B/$name-install"
  cmake --install "$B/$name" --prefix "$B/$name-install" --component cpp > /dev/null
  local flags="-fsanitize=$san -fno-omit-frame-pointer -fno-sanitize-recover=all -g"
  cmake -S tests/consumer -B "$B/$name-consumer" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_PREFIX_PATH="$PWD/$B/$name-install" -DCMAKE_CXX_FLAGS="$flags" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=$san" >> "$B/$name.log"
  cmake --build "$B/$name-consumer" >> "$B/$name.log"
}

# A fuzz run: a crash, a sanitizer report, a hang (10 s on one input) or an
# out-of-memory input fails it; its log is shown then.
fuzz() {  # log command... corpus
  local log=$1
  shift
  if ! "$@" -max_total_time="$FUZZ_SECONDS" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 > "$log" 2>&1; then
    tail -40 "$log" >&2
    echo "sanitize: the fuzz run $* found a problem (log: $log)" >&2
    exit 1
  fi
  grep -E "^stat::number_of_executed_units" "$log" | sed "s|^|  $(basename "$2"): |"
}

mkdir -p "$B"
echo "sanitize: files for the C++ host"
"$PY" - "$B/data" <<'PY'
import pathlib, sys
import numpy as np
import gplvm_ik
from gplvm_ik import datasets
out = pathlib.Path(sys.argv[1]); out.mkdir(parents=True, exist_ok=True)
d = datasets.synthetic_catches(n_trials=4, seed=0)
for name, kind in (("plain", {}), ("structured", {"back_constraints": "rbf", "dynamics": "gpdm"})):
    gplvm_ik.ScaledGPLVM(2, **kind).fit(d.poses, max_iters=40, progress=False).save(out / f"{name}.gplvm")
d.skeleton.save(out / "catch.skel")
np.savetxt(out / "targets.csv", d.skeleton.effector_positions(d.poses.trial(3).Y), delimiter=",", fmt="%.17g")
np.savetxt(out / "x.csv", np.random.default_rng(0).normal(size=(5, 2)), delimiter=",", fmt="%.17g")
PY

echo "sanitize: AddressSanitizer + UndefinedBehaviorSanitizer build (library, tests, host)"
build asan address,undefined -DGPLVM_IK_BUILD_TESTS=ON
(cd "$B/asan" && ctest --output-on-failure -j2 | tail -3)
host="$B/asan-consumer/gplvm_ik_consumer"
for m in plain structured; do
  "$host" predict "$B/data/$m.gplvm" "$B/data/x.csv" "$B/data/pred.csv" > /dev/null
  "$host" stream "$B/data/$m.gplvm" "$B/data/catch.skel" "$B/data/targets.csv" "$B/data/out.csv" | tail -1
  "$host" stream "$B/data/$m.gplvm" "$B/data/catch.skel" "$B/data/targets.csv" "$B/data/out.csv" --max-ms 0.05 | tail -1
  "$host" parallel "$B/data/$m.gplvm" "$B/data/catch.skel" "$B/data/targets.csv" 4
done
# Bad input must be a clean error, not a sanitizer report.
printf 'not a model' > "$B/data/bad.gplvm"
if "$host" predict "$B/data/bad.gplvm" "$B/data/x.csv" "$B/data/pred.csv" 2> "$B/data/err.txt"; then
  echo "sanitize: a corrupt model file was accepted" >&2; exit 1
fi
grep -q "bad magic" "$B/data/err.txt"

echo "sanitize: ThreadSanitizer build (library, tests, host with threads)"
build tsan thread -DGPLVM_IK_BUILD_TESTS=ON
# GCC 12's ThreadSanitizer cannot map its shadow memory under some kernels'
# address-space randomisation: run its binaries with randomisation off.
norandom=()
if command -v setarch > /dev/null && setarch "$(uname -m)" -R true 2> /dev/null; then norandom=(setarch "$(uname -m)" -R); fi
(cd "$B/tsan" && "${norandom[@]}" ctest --output-on-failure -j2 | tail -3)
for m in plain structured; do
  "${norandom[@]}" "$B/tsan-consumer/gplvm_ik_consumer" parallel "$B/data/$m.gplvm" "$B/data/catch.skel" "$B/data/targets.csv" 8
done

F=build/fuzz  # built by `make fuzz`
if [ -x "$F/tests/fuzz/fuzz_model_file" ]; then
  echo "sanitize: libFuzzer, ${FUZZ_SECONDS} s per file reader"
  "$PY" tools/fuzz_corpus.py "$B/corpus"
  for t in model skeleton hierarchical; do
    fuzz "$B/fuzz_$t.log" "$F/tests/fuzz/fuzz_${t}_file" "$B/corpus/$t"
  done
else
  echo "sanitize: no libFuzzer targets in $F (make fuzz builds them with clang): libFuzzer runs skipped"
fi
if "$PY" -c "import atheris" 2> /dev/null; then
  echo "sanitize: atheris on the BVH reader, ${FUZZ_SECONDS} s"
  mkdir -p "$B/corpus/bvh"
  "$PY" -c "from gplvm_ik import datasets; datasets.synthetic_catches(n_trials=1, seed=0).poses.trial(0).to_bvh('$B/corpus/bvh/catch.bvh')"
  fuzz "$B/fuzz_bvh.log" "$PY" tests/fuzz/fuzz_bvh.py "$B/corpus/bvh"
else
  echo "sanitize: atheris not installed: the BVH fuzz run skipped (make fuzz installs it)"
fi
echo "sanitize: clean"
