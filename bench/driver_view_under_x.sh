#!/bin/bash
# The driver's view in a real window: a synthetic pedal participant drives the default protocol's
# view in real time under Xvfb, once with no car ahead (towards the lights) and once 30 m behind a
# car on GLOSA; the X root window is captured every 2 s (docs/design.md §11.10).
#   apt-get install xvfb xdotool imagemagick;  bash bench/driver_view_under_x.sh [OUT]
set -u
OUT=${1:-/tmp/driver-view}
rm -rf "$OUT"; mkdir -p "$OUT"
Xvfb :96 -screen 0 1280x720x24 >/dev/null 2>&1 & XPID=$!
trap 'kill $XPID 2>/dev/null' EXIT
sleep 1
export DISPLAY=:96 SDL_AUDIODRIVER=dummy
for gap in 0 30; do
  cat > "$OUT/view-$gap.toml" <<TOML
name = "driver-view"
view = "driver"
lead_vehicle_gap_m = $gap.0
lead_vehicle_driving = "glosa"
[practice]
name = "practice"
duration_s = 2.0
[[blocks]]
name = "passive"
condition = "passive"
seed = 1
duration_s = 60.0
TOML
  driverloop session --participant P90 --synthetic pedal --realtime --protocol "$OUT/view-$gap.toml" \
    --out "$OUT/root-$gap" > "$OUT/session-$gap.log" 2>&1 & SPID=$!
  for i in $(seq 60); do WID=$(xdotool search --class driverloop 2>/dev/null | head -1); [ -n "$WID" ] && break; sleep 0.5; done
  echo "gap $gap m: window $WID"
  for t in $(seq -w 0 2 90); do    # SPACE starts each block (the participant's key); it does nothing while driving
    import -window root "$OUT/gap$gap-$t.png"; xdotool key --window "$WID" space 2>/dev/null; sleep 2
    kill -0 $SPID 2>/dev/null || break
  done
  wait $SPID; echo "session exit $?"
done
