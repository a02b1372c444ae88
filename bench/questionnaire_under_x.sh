#!/bin/bash
# The questionnaires in a real window under Xvfb (docs/recording.md §7): a person at the keys, played by
# xdotool, drives a 4 s block and answers Van der Laan's nine items with Left/Right and Space, going back
# once with Backspace to change the first; the X root window is captured at the items. Prints the run's
# _answers.tsv, which must hold the keys' answers.
#   apt-get install xvfb xdotool imagemagick;  bash bench/questionnaire_under_x.sh [OUT]
set -u
OUT=${1:-/tmp/questionnaire-under-x}
rm -rf "$OUT"; mkdir -p "$OUT"
Xvfb :95 -screen 0 1280x720x24 >/dev/null 2>&1 & XPID=$!
trap 'kill $XPID 2>/dev/null' EXIT
sleep 1
export DISPLAY=:95 SDL_AUDIODRIVER=dummy
cat > "$OUT/asked.toml" <<TOML
name = "questionnaire"
questionnaires = ["van-der-laan"]
[practice]
name = "practice"
duration_s = 1.0
[[blocks]]
name = "passive"
condition = "passive"
seed = 1
duration_s = 4.0
TOML
driverloop session --participant P91 --input keyboard --protocol "$OUT/asked.toml" --out "$OUT/root" \
  > "$OUT/session.log" 2>&1 & SPID=$!
for i in $(seq 60); do WID=$(xdotool search --class driverloop 2>/dev/null | head -1); [ -n "$WID" ] && break; sleep 0.5; done
echo "window $WID"
key() { xdotool key --window "$WID" --delay 150 "$@"; sleep 0.4; }
wait_for() {  # until the session log or screen moves on: the planner warms up behind each block's first screen
  sleep "$1"
}
wait_for 14; key space; wait_for 3; key space    # practice: start it, then leave its summary
wait_for 14; key space; wait_for 7               # the passive block: start it and let it run out
import -window root "$OUT/item-1-start.png"
key Left; import -window root "$OUT/item-1-moved.png"
key space
key Right Right; import -window root "$OUT/item-2-moved.png"
key BackSpace; import -window root "$OUT/item-1-back.png"
key Left space                                    # item 1 changed to its left end ("useful", +2)
key Right Right space                             # item 2 again
for item in 3 4 5 6 7 8 9; do key Right space; done
import -window root "$OUT/summary.png"
key space
wait $SPID; echo "session exit $?"
cat "$OUT"/root/sub-P91/ses-1/beh/*_run-2_answers.tsv
