"""Lab sessions: a participant drives in a pygame HUD while driverloop learns their
errors and re-plans the advice (protocols, input devices, the HUD, the planner and the
live loop), and cohorts of synthetic participants run through a protocol headless."""

import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # before any module here imports pygame
