#!/usr/bin/env bash
# Side by side on one synthetic capture: y-tal's phasor-field solver (Python peer, single
# process) and `nlos reconstruct` (confocal fast path), same tal HDF5 file, same pulse and depths.
#   python3 -m venv /tmp/ytal && /tmp/ytal/bin/pip install y-tal   # once
# The capture is the issue's benchmark scene: confocal, 64 x 64 wall points over 1 m, 1024 bins of
# 5 mm optical path, the "NLOS" letters at 0.6 m; lambda_c = 6 cm, 4 cycles, 41 depths 0.40-0.80 m.
set -euo pipefail
cd "$(dirname "$0")/.."
YTAL=${YTAL:-/tmp/ytal}
out=target/compare-ytal
mkdir -p "$out"
cargo build -q --release -p nlos-cli --features hdf5
nlos=target/release/nlos
"$nlos" simulate --output "$out/capture.hdf5" --scene letters --depth 0.6 --wall-size 1 \
    --wall-points 64 --bins 1024 --bin-width 0.005 --quiet
for i in 1 2 3 4 5; do
    "$nlos" reconstruct "$out/capture.hdf5" --wavelength 0.06 --cycles 4 --depths 0.40:0.80:0.01 \
        --output "$out/nlos.npy" --json "$out/nlos-$i.json" --quiet --backend cpu
done
# tal logs to stdout: the result is the last line.
"$YTAL/bin/python" scripts/peer_ytal.py "$out/capture.hdf5" "$out/nlos.npy" 0.40 0.80 0.01 0.06 4 3 \
    > "$out/ytal.log"
tail -n 1 "$out/ytal.log" > "$out/ytal.json"
python3 - "$out" <<'PY'
import glob, json, os, statistics, sys
d = sys.argv[1]
runs = [json.load(open(p)) for p in sorted(glob.glob(os.path.join(d, "nlos-*.json")))]
# The JSON asks for the method choice's predicted errors, which y-tal does not compute: the
# reconstruction is the wall time less that choice (plan and reconstruction, no file I/O).
ours = statistics.median(r["wall_time_s"] - r.get("choice_time_s", 0.0) for r in runs)
choice = statistics.median(r.get("choice_time_s", 0.0) for r in runs)
peer = json.load(open(os.path.join(d, "ytal.json")))
print(f"y-tal pf.solve median {peer['median_s']:.3f} s ({peer['times_s']})")
print(f"nlos reconstruct median {ours:.4f} s (plan and reconstruction, of {len(runs)} runs; "
      f"the predicted-error choice another {choice:.4f} s)")
print(f"ratio {peer['median_s'] / ours:.0f}x")
print(f"peaks (z, y, x): y-tal {peer['peak_tal_zyx']}, nlos {peer['peak_nlos_zyx']}")
print(f"correlation of the volumes {peer['volume_correlation']:.4f}, of the MIPs {peer['mip_correlation']:.4f}")
PY
