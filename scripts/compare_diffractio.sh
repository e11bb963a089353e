#!/usr/bin/env bash
# Side-by-side: diffractio RS (Python peer) and nlos `propagate` (criterion) on the same problem,
# same machine, one run. Prints medians and ratios.
#
#   python3 -m venv /tmp/peers && /tmp/peers/bin/pip install numpy scipy diffractio   # once
#   scripts/compare_diffractio.sh            # PEERS=/tmp/peers by default
set -euo pipefail
cd "$(dirname "$0")/.."
PEERS=${PEERS:-/tmp/peers}
out=target/compare
mkdir -p "$out"

echo "== diffractio RS (peer)" >&2
"$PEERS/bin/python" scripts/peer_diffractio.py 128 256 512 1024 --undersampled-dx --no-grid-check \
    > "$out/diffractio.jsonl"

echo "== nlos accuracy on the same problem (nlos demo)" >&2
cargo build --release -q -p nlos-cli
for n in 128 256 512 1024; do
    for p in f64 f32; do
        target/release/nlos demo --n "$n" --precision "$p" --out "$out/demo-$n-$p" >/dev/null
    done
done

echo "== one command, cold process: python + diffractio RS vs nlos propagate (median of 5)" >&2
# Each run a fresh process, as from the shell: the peer's interpreter start and imports, ours
# process start, NPY read, plan, kernel spectrum, propagation, checks and the atomic NPY write.
python3 - "$out" "$PEERS/bin/python" target/release/nlos > "$out/cold.jsonl" <<'PY'
import json, statistics, subprocess, sys, time
out, py, nlos = sys.argv[1:4]
def wall(cmd):
    ts = []
    for _ in range(5):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)
for n in [128, 256, 512, 1024]:
    peer = wall([py, "scripts/peer_diffractio_cold.py", str(n)])
    ours = wall([nlos, "propagate", f"{out}/demo-{n}-f64/beam/input.npy", "-o", f"{out}/cold-{n}.npy",
                 "--dx", "0.3e-6", "--wavelength", "0.6328e-6", "--z", "40e-6", "--kernel", "rs1"])
    print(json.dumps({"n": n, "diffractio_cold_s": peer, "nlos_cold_s": ours}))
PY

echo "== nlos criterion (group propagate)" >&2
cargo bench -q -p nlos-benches --bench propagate -- "propagate" >&2

python3 - "$out" <<'PY'
import json, os, sys
out = sys.argv[1]
peer = {}
for line in open(os.path.join(out, "diffractio.jsonl")):
    r = json.loads(line)
    if r.get("setting", "main") == "main":
        peer[r["n"]] = r
def median_ms(group, ident, n):
    p = os.path.join("target", "criterion", group, ident, str(n), "new", "estimates.json")
    if not os.path.exists(p):
        return None
    return json.load(open(p))["median"]["point_estimate"] / 1e6
print("n     diffractio_RS_ms  err_rel_l2 | nlos method          full_ms  exec_ms  err_rel_l2  speedup_full  speedup_exec")
for n in sorted(peer):
    pr = peer[n]
    for ident in ["cpu-fft-f64", "cpu-fft-f32", "cpu-asm-f64", "cpu-asm-f32"]:
        full = median_ms("propagate", ident, n)
        ex = median_ms("propagate_execute", ident, n)
        prec = ident.split("-")[-1]
        rep = os.path.join(out, f"demo-{n}-{prec}", "beam", "report.json")
        err = json.load(open(rep))["rel_l2_error"] if os.path.exists(rep) and "fft" in ident else float("nan")
        pm = pr["median_s"] * 1e3
        print(f"{n:<5} {pm:>16.2f}  {pr['rel_l2_error']:.2e} | {ident:<20} {full or float('nan'):>7.2f}  {ex or float('nan'):>7.2f}  {err:.2e}    {pm/(full or float('nan')):>9.2f}x   {pm/(ex or float('nan')):>9.2f}x")
print()
print("n     one command, cold: python + diffractio RS | nlos propagate | ratio")
for line in open(os.path.join(out, "cold.jsonl")):
    r = json.loads(line)
    p, o = r["diffractio_cold_s"] * 1e3, r["nlos_cold_s"] * 1e3
    print(f"{r['n']:<5} {p:>40.1f} ms | {o:>11.1f} ms | {p / o:>5.1f}x")
PY
