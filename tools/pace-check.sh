#!/usr/bin/env bash
# Pace check (issue 4): runs gearwatch-sim at --pace realtime for SECONDS (default 60)
# while injecting crack changes every 10 s, then prints the achieved sample rate over
# the run from the simulator's own frame count: frames × samples / wall time, against
# the nominal 10 kHz. Run from the repository root: tools/pace-check.sh [SECONDS]
set -euo pipefail
secs=${1:-60}
cargo build --release -q --bin gearwatch-sim --bin gearctl
export GEARWATCH_IOX_PREFIX="gwpace$$_"
bin=target/release
$bin/gearwatch-sim --pace realtime --machine pace 2>/dev/null &
sim=$!
trap 'kill -TERM $sim 2>/dev/null; wait $sim 2>/dev/null || true' EXIT
frames() { $bin/gearctl status --machine pace --json --timeout-s 30 | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["frames_published"])'; }
f0=$(frames); t0=$(date +%s.%N)
elapsed=0; depth=0.5
while (( elapsed < secs )); do
  sleep 10; elapsed=$((elapsed + 10))
  $bin/gearctl inject --machine pace --depth-mm "$depth" >/dev/null
  depth=$(python3 -c "print(round($depth + 0.5, 2))")
done
f1=$(frames); t1=$(date +%s.%N)
python3 - "$f0" "$f1" "$t0" "$t1" <<'PY'
import sys
f0, f1, t0, t1 = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
rate = (f1 - f0) * 1024 / (t1 - t0)
print(f"frames {f1 - f0} in {t1 - t0:.2f} s wall: achieved {rate:.1f} samples/s, "
      f"{(rate / 10000 - 1) * 100:+.3f} % from nominal 10 kHz (status polling adds up to one frame, 0.1 s, of slack)")
PY
