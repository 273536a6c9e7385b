#!/usr/bin/env bash
# Pace check: runs gearwatch-sim at --pace realtime for about SECONDS (default
# 60) while `gearctl scenario` injects changes (a crack growing every 5 s, a speed step
# and a load step), then prints the achieved sample rate over the run from the
# simulator's own frame count: frames × samples / wall time, against the nominal 10 kHz.
# Run from the repository root: tools/pace-check.sh [SECONDS]
set -euo pipefail
secs=${1:-60}
cargo build --release -q --bin gearwatch-sim --bin gearctl
export GEARWATCH_IOX_PREFIX="gwpace$$_"
bin=target/release
scn=$(mktemp --suffix .toml)
steps=$(( secs / 5 ))
cat > "$scn" <<TOML
description = "pace check: crack growth every 5 s, speed and load steps"
[[ramp]]
from_s = 5.0
to_s = $(( steps * 5 )).0
steps = $steps
depth_mm = [0.5, 3.5]
[[step]]
at_s = $(( secs / 2 )).5
speed_rpm = 1100.0
[[step]]
at_s = $(( secs * 3 / 4 )).5
load_nm = 70.0
TOML
$bin/gearwatch-sim --pace realtime --machine pace 2>/dev/null &
sim=$!
trap 'kill -TERM $sim 2>/dev/null; wait $sim 2>/dev/null || true; rm -f "$scn"' EXIT
frames() { $bin/gearctl status --machine pace --json --timeout-s 30 | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["frames_published"])'; }
f0=$(frames); t0=$(date +%s.%N)
$bin/gearctl scenario "$scn" --machine pace | sed 's/^/  /'
sleep 1
f1=$(frames); t1=$(date +%s.%N)
python3 - "$f0" "$f1" "$t0" "$t1" <<'PY'
import sys
f0, f1, t0, t1 = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
rate = (f1 - f0) * 1024 / (t1 - t0)
print(f"frames {f1 - f0} in {t1 - t0:.2f} s wall: achieved {rate:.1f} samples/s, "
      f"{(rate / 10000 - 1) * 100:+.3f} % from nominal 10 kHz (status polling adds up to one frame, 0.1 s, of slack)")
PY
