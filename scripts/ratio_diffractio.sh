#!/usr/bin/env bash
# Interleaved side-by-side of diffractio RS (the Python peer) and the prebuilt nlos engine on the
# same problem: each round times diffractio (scripts/peer_diffractio.py, median of its calls),
# then nlos prebuilt f64 and f32 (benches example exec_loop, median of its calls), one after the
# other, and prints the round's ratios; the last lines are the medians of the ratios.
#
# compare_diffractio.sh runs each side once, minutes apart; on a shared machine whose speed changes
# from minute to minute, its ratios can be off by 2x (one of its runs measured diffractio at twice
# its usual time). Ratios from alternated rounds are what to quote for a speed-up.
#
#   python3 -m venv /tmp/peers && /tmp/peers/bin/pip install numpy scipy diffractio   # once
#   scripts/ratio_diffractio.sh [N ...]      # default 512 1024; ROUNDS=7, PEERS=/tmp/peers
set -euo pipefail
cd "$(dirname "$0")/.."
PEERS=${PEERS:-/tmp/peers}
ROUNDS=${ROUNDS:-7}
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(512 1024)
cargo build --release -q -p nlos-benches --example exec_loop
exe=target/release/examples/exec_loop
out=$(mktemp)
trap 'rm -f "$out"' EXIT
for n in "${sizes[@]}"; do
    reps=$((200 * 512 * 512 / (n * n)))
    [ "$reps" -ge 5 ] || reps=5
    for r in $(seq "$ROUNDS"); do
        peer=$("$PEERS/bin/python" scripts/peer_diffractio.py "$n" --undersampled-dx --no-grid-check |
            python3 -c 'import json, sys
for line in sys.stdin:
    line = line.strip()
    if line.startswith("{"):
        d = json.loads(line)
        if d.get("setting", "main") == "main" and "median_s" in d:
            print(d["median_s"] * 1e3)
            break')
        # exec_loop prints "<prec> n=<n>: min <ms> ms median <ms> ms".
        f64=$("$exe" "$n" f64 "$reps" | awk '{print $(NF-1)}')
        f32=$("$exe" "$n" f32 "$reps" | awk '{print $(NF-1)}')
        echo "$n $r $peer $f64 $f32" | tee -a "$out" >&2
    done
done
python3 - "$out" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
print("n     round  diffractio_ms  nlos_f64_ms  ratio_f64  nlos_f32_ms  ratio_f32")
by_n = {}
for n, r, p, a, b in rows:
    p, a, b = float(p), float(a), float(b)
    by_n.setdefault(int(n), []).append((p / a, p / b))
    print(f"{n:<5} {r:>5}  {p:>13.2f}  {a:>11.3f}  {p / a:>8.1f}x  {b:>11.3f}  {p / b:>8.1f}x")
for n, v in sorted(by_n.items()):
    f64 = sorted(x for x, _ in v)
    f32 = sorted(y for _, y in v)
    print(f"n = {n}: prebuilt f64 {statistics.median(f64):.1f}x (range {f64[0]:.1f}-{f64[-1]:.1f}), "
          f"f32 {statistics.median(f32):.1f}x (range {f32[0]:.1f}-{f32[-1]:.1f}) over {len(v)} rounds")
PY
