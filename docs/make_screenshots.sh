#!/usr/bin/env bash
# Renders the HUD screenshots shown in the README: a headless session with the paper's
# driver at the pedals, saved every 3 simulated seconds (deterministic for the seed).
set -euo pipefail
cd "$(dirname "$0")"
work=$(mktemp -d)
SDL_VIDEODRIVER=dummy SDL_AUDIODRIVER=dummy driverloop session --participant P03 --headless \
    --synthetic markov:paper-scenario-1 --duration 60 --screenshot "$work/shots" --screenshot-every 3 \
    --out "$work/lab" > /dev/null
cp "$work/shots/practice_0021s.png" hud-red-light.png
cp "$work/shots/practice_0006s.png" hud-green-approach.png
cp "$work/shots/practice_instructions.png" hud-instructions.png
cp "$work/shots/practice_summary.png" hud-summary.png
rm -rf "$work"
