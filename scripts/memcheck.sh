#!/usr/bin/env bash
# valgrind memcheck of every FMU (or the ones given), driven by fmpy: a short run of each with
# instantiate, steps, FMU state get/set/serialize/deserialize, a forged state, a refused set,
# reset, free (tests/memcheck_run.py). Suppressions: scripts/valgrind.supp (each with its reason).
# Output: build/memcheck/memcheck.xml (valgrind's), build/memcheck/run.txt (the run's output);
# the verdict is printed and is the exit status (tests/memcheck_run.py --report).
#   scripts/memcheck.sh                 every FMU in build/fmus, FMI 2.0 and FMI 3.0 (fmi3/)
#   scripts/memcheck.sh build/fmus/AmdmCircuit.fmu
#   scripts/memcheck.sh --selftest     a deliberate importer bug (an overstated buffer size):
#                                      must FAIL, naming an invalid write in our frame
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
if ! command -v valgrind >/dev/null; then
    if [[ $(id -u) -eq 0 ]]; then
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq valgrind >/dev/null
    else
        echo "memcheck: valgrind is missing and we are not root: run 'sudo apt-get install valgrind'"; exit 1
    fi
fi
[[ -f build/env.sh ]] || scripts/setup.sh
# shellcheck disable=SC1091
source build/env.sh
OUT="$ROOT/build/memcheck"
mkdir -p "$OUT"
RUN=()
if [[ "${1:-}" == "--selftest" ]]; then RUN=(--selftest build/fmus/DriveSource.fmu); OUT="$OUT/selftest"; mkdir -p "$OUT"
elif [[ $# -gt 0 ]]; then RUN=("$@")
else RUN=(build/fmus/*.fmu build/fmus/fmi3/*.fmu); fi
# PYTHONMALLOC=malloc: CPython's small-object allocator hands out memory valgrind cannot track
PYTHONMALLOC=malloc valgrind --tool=memcheck --suppressions=scripts/valgrind.supp \
    --leak-check=full --show-leak-kinds=definite --num-callers=40 \
    --xml=yes --xml-file="$OUT/memcheck.xml" \
    .venv/bin/python tests/memcheck_run.py "${RUN[@]}" > "$OUT/run.txt" 2>&1 || {
        echo "memcheck: the run itself failed:"; tail -20 "$OUT/run.txt"; exit 1; }
{ grep -E ": ok " "$OUT/run.txt" || true; } | sed "s/^/  ran /"
.venv/bin/python tests/memcheck_run.py --report "$OUT/memcheck.xml"
