"""Lab sessions: a participant drives in a pygame HUD while driverloop learns their
errors and re-plans the advice (protocols, input devices, the HUD, the recorder and
the live loop)."""

import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # before any module here imports pygame
