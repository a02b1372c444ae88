#!/usr/bin/env bash
# The keyboard lever in a real window under Xvfb, pressed through X by xdotool: 7 taps of Up
# 120 ms apart, 7 of Down, then 7 of Up 4 ms apart (several within one 60 Hz frame) and 7
# of Down. Prints every change of the lever's level in the practice block's frames.tsv:
# it should climb to 0.7 and come back to 0 twice (docs/findings.md, "Key presses").
#
# Needs: apt-get install xvfb xdotool imagemagick   Run: bash bench/keyboard_under_x.sh [OUT]
set -euo pipefail
OUT=${1:-$(mktemp -d)}
mkdir -p "$OUT"
Xvfb :97 -screen 0 1280x800x24 >/dev/null 2>&1 &
XPID=$!
trap 'kill $XPID 2>/dev/null || true' EXIT
sleep 1
export DISPLAY=:97
driverloop session --participant P90 --input keyboard --keyboard-mode lever --duration 20 --out "$OUT/root" \
  > "$OUT/session.log" 2>&1 &
SPID=$!
WID=""
for _ in $(seq 60); do
  WID=$(xdotool search --class driverloop 2>/dev/null | head -1 || true)
  [ -n "$WID" ] && break
  sleep 0.5
done
[ -n "$WID" ] || { echo "no driverloop window appeared" >&2; exit 1; }
sleep 12                                            # the planner warms up behind "Preparing the advice..."
xdotool key --window "$WID" space; sleep 2          # the practice block starts
xdotool key --delay 120 Up Up Up Up Up Up Up; sleep 2
import -window root "$OUT/lever-up.png"
xdotool key --delay 120 Down Down Down Down Down Down Down; sleep 2
xdotool key --delay 4 Up Up Up Up Up Up Up; sleep 2
import -window root "$OUT/lever-fast-up.png"
xdotool key --delay 4 Down Down Down Down Down Down Down; sleep 2
xdotool key --window "$WID" Escape; sleep 1; xdotool key --window "$WID" Escape || true
wait $SPID
python - "$OUT" <<'EOF'
import glob, sys
import pandas as pd
frames = pd.read_csv(sorted(glob.glob(f"{sys.argv[1]}/root/sub-P90/ses-1/beh/*_run-1_frames.tsv"))[0], sep="\t")
level = (frames["throttle"] - frames["brake"]).round(3) + 0.0  # no -0.0
changed = frames.loc[level.diff().fillna(level) != 0, ["onset_s", "frame"]].assign(level=level)
print(changed.to_string(index=False))
print(f"highest level {level.max():.1f}, last {level.iloc[-1]:.1f}")
EOF
