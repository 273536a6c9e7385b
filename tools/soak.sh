#!/usr/bin/env bash
# Soak run of the daemons: builds them, then runs tools/soak.py, which drives a
# simulator and a detector with a recorder and an alarm follower attached, a scenario of
# crack injections and speed steps, and periodic SIGKILLs and restarts of both daemons,
# and prints what survived. Run from the repository root:
#   tools/soak.sh [--minutes N] [--pace F] [--kill-every-s S] [--cycle-s S]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q --bin gearwatch-sim --bin gearwatch-detect --bin gearctl
exec python3 tools/soak.py "$@"
