#!/usr/bin/env bash
# Renders the HUD screenshots of the README and docs/design.md §11 in a real window on a
# virtual screen: Xvfb gives the display, xdotool presses SPACE on the instruction and
# summary screens as a participant would, and ImageMagick's `import -window root` takes
# each picture. A synthetic keyboard participant drives the default protocol in real
# time, 30 s a block. Needs: apt-get install xvfb xdotool imagemagick.
set -euo pipefail
cd "$(dirname "$0")"
work=$(mktemp -d)
Xvfb :97 -screen 0 1280x720x24 >/dev/null 2>&1 &
xvfb=$!
trap 'kill $xvfb 2>/dev/null || true; cat "$work/log" >&2; rm -rf "$work"' EXIT
export DISPLAY=:97 SDL_AUDIODRIVER=dummy
sleep 2
driverloop session --participant P03 --synthetic keyboard --duration 30 --out "$work/lab" > "$work/log" 2>&1 &
session=$!
shot() { import -window root "$1"; }
for _ in $(seq 120); do xdotool search --name driverloop >/dev/null 2>&1 && break; sleep 0.5; done
sleep 6; shot hud-instructions.png                      # the practice's instructions, while the planner warms up
xdotool key space; sleep 11; shot hud-red-light.png     # practice: a red light ahead, its countdown and distance
sleep 12; shot hud-green-approach.png                   # practice: closer to the light
sleep 9; shot hud-summary.png                           # the practice's end-of-block summary
while kill -0 $session 2>/dev/null; do xdotool key space; sleep 1; done
# the plan's trace below the cue (protocol key plan_trace_s, off in the default protocol)
default=$(python -c 'from driverloop_data import resource; print(resource("protocols/default.toml"))')
sed 's/^plan_trace_s = 0.0 /plan_trace_s = 5.0 /' "$default" > "$work/trace.toml"
driverloop session --participant P03 --synthetic keyboard --duration 30 --protocol "$work/trace.toml" \
    --out "$work/trace" >> "$work/log" 2>&1 &
session=$!
sleep 2; for _ in $(seq 120); do xdotool search --name driverloop >/dev/null 2>&1 && break; sleep 0.5; done
sleep 6; xdotool key space; sleep 22; shot hud-plan-trace.png   # practice: the trace of the plan's next 5 s
while kill -0 $session 2>/dev/null; do xdotool key space; sleep 1; done
