"""Who answers a questionnaire, and with what: a person's keys, joystick or pedals, or a script.

Every answerer is :class:`Controls`: pygame events and the screen shown
(:class:`study.lab.questionnaire.ItemShown`) in, an intent out (``left``, ``right``,
``confirm``, ``back``). A person answers with the keys or device they drive with
(:class:`KeyControls`, :class:`PedalControls`). Tests, cohorts and screenshots use a
:class:`ScriptedAnswerer`, which reads only what the screen shows and moves the cursor to
answers drawn from an :class:`AnswerScript` (``driverloop session --answers FILE``,
docs/recording.md §8).
"""

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import pygame

from study.configfile import read_toml
from study.errors import InputError
from study.instruments import INSTRUMENTS
from study.lab.questionnaire import ItemShown
from study.recording.protocol import CONDITIONS

MAX_SPREAD_STEPS = 10.0
"""The widest spread of a scripted answer about its centre (boxes)."""
MAX_TIME_S = 10.0
"""The longest a scripted answerer reads an item or takes over a move (s): at most both,
a questionnaire of every shipped instrument lasts 1,860 s, within
:data:`study.lab.questionnaire.MAX_SIMULATED_S`."""
PRESSED = 0.5
"""A pedal counts as pressed beyond this travel."""


class Controls(Protocol):
    hint: str
    """How to answer with these controls, as the screen says it."""

    def handle_event(self, event) -> str | None:
        """The intent of a pygame event, if it has one."""

    def poll(self, shown: ItemShown, now_s: float) -> str | None:
        """The intent of this frame that no event carries (a device's axes, a script)."""


class KeyControls:
    """The keyboard: Left/Right (or A/D) move the cursor, Space or Enter confirms, Backspace goes back."""

    hint = "LEFT / RIGHT choose    SPACE confirms    BACKSPACE goes back"
    KEYS = {pygame.K_LEFT: "left", pygame.K_a: "left", pygame.K_RIGHT: "right", pygame.K_d: "right",
            pygame.K_SPACE: "confirm", pygame.K_RETURN: "confirm", pygame.K_KP_ENTER: "confirm",
            pygame.K_BACKSPACE: "back"}

    def handle_event(self, event) -> str | None:
        return self.KEYS.get(event.key) if event.type == pygame.KEYDOWN else None

    def poll(self, shown: ItemShown, now_s: float) -> str | None:
        return None


class PedalControls(KeyControls):
    """A joystick or pedal set, through its calibration: a press of the brake moves the cursor left,
    of the throttle right; any button, or both pedals pressed together, confirms. The keys work too.

    Parameters
    ----------
    source : study.lab.inputs.JoystickInput
        The session's device, read as it is while driving.
    """

    hint = "brake / throttle choose    both pedals or a button confirm    BACKSPACE goes back"

    def __init__(self, source):
        self.source = source
        self.was = (False, False)

    def handle_event(self, event) -> str | None:
        if event.type == pygame.JOYBUTTONDOWN:
            return "confirm"
        return super().handle_event(event)

    def poll(self, shown: ItemShown, now_s: float) -> str | None:
        pedals = self.source.read(None)
        if pedals is None:  # the device is lost: nothing moves until it returns
            return None
        now = (pedals.throttle > PRESSED, pedals.brake > PRESSED)
        was, self.was = self.was, now
        if all(now):
            return "confirm" if not all(was) else None
        if now[0] and not was[0]:
            return "right"
        if now[1] and not was[1]:
            return "left"
        return None


@dataclass(frozen=True)
class AnswerScript:
    """How a scripted participant answers, by condition (an ``--answers`` file).

    Attributes
    ----------
    centres : dict
        (condition, instrument id) -> the centre of each item's answer, as coded values
        (:meth:`study.instruments.Instrument.value`: +2 the positive word for Van der Laan).
    spread_steps : float
        The standard deviation of an answer about its centre, in boxes; answers are drawn,
        rounded to a box and kept on the scale.
    read_s, move_s : float
        How long the answerer reads an item before moving, and takes per move (s).
    change_share : float
        The share of items the answerer first sets one box past the answer and corrects.
    source : str
        The file it was read from.
    """

    centres: dict
    spread_steps: float = 0.5
    read_s: float = 1.5
    move_s: float = 0.3
    change_share: float = 0.2
    source: str = ""

    def to_json(self) -> dict:
        """The script as it would be written (without its source), for a cohort's configuration."""
        tables: dict = {}
        for (condition, instrument), centres in sorted(self.centres.items()):
            tables.setdefault(condition, {})[instrument] = list(centres)
        return {"spread_steps": self.spread_steps, "read_s": self.read_s, "move_s": self.move_s,
                "change_share": self.change_share, **tables}

    def require(self, condition: str, instruments) -> None:
        """InputError naming the missing key unless the script answers ``instruments`` in ``condition``."""
        for instrument in instruments:
            if (condition, instrument) not in self.centres:
                raise InputError(f"{self.source}: missing key '{condition}.{instrument}' (expected the answers "
                                 f"of {instrument} after a block of condition {condition})")


SCRIPT_KEYS = ("spread_steps", "read_s", "move_s", "change_share")


def load_answer_script(path: Path) -> AnswerScript:
    """The answer script in the TOML file ``path``, checked whole (one-line InputError naming the key).

    The file has the numbers of :data:`SCRIPT_KEYS` at its top and one table per
    condition, in which each instrument's id maps to an array of one centre per item::

        spread_steps = 0.5
        [personalised]
        van-der-laan = [1, 1, 1, 1, 1, 1, 1, 1, 1]
        nasa-rtlx = [40, 10, 30, 30, 40, 20]
    """
    source = str(path)
    data = read_toml(Path(path))
    numbers, centres = {}, {}
    for key, value in data.items():
        if key in SCRIPT_KEYS:
            limit = 1.0 if key == "change_share" else MAX_SPREAD_STEPS if key == "spread_steps" else MAX_TIME_S
            if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value <= limit:
                raise InputError(f"{source}: {key}: expected a number in [0, {limit:g}], got {str(value)[:40]}")
            numbers[key] = float(value)
            continue
        if not isinstance(value, dict) or key not in CONDITIONS:
            raise InputError(f"{source}: {key}: expected one of {', '.join(SCRIPT_KEYS)}, or a table of the "
                             f"answers in a condition ({', '.join(CONDITIONS)})")
        for instrument, items in value.items():
            centres[(key, instrument)] = _centres(source, f"{key}.{instrument}", instrument, items)
    return AnswerScript(centres, source=source, **numbers)


def _centres(source: str, key: str, instrument: str, items) -> tuple[float, ...]:
    if instrument not in INSTRUMENTS:
        raise InputError(f"{source}: {key}: unknown instrument (expected one of {', '.join(INSTRUMENTS)})")
    scale = INSTRUMENTS[instrument]
    if not isinstance(items, list) or len(items) != len(scale.items) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and scale.lowest <= v <= scale.highest
            for v in items):
        raise InputError(f"{source}: {key}: expected an array of {len(scale.items)} numbers from {scale.lowest} to "
                         f"{scale.highest}, one per item")
    return tuple(float(v) for v in items)


class ScriptedAnswerer:
    """A participant who answers by an :class:`AnswerScript`, reading only the screen.

    For each item it draws its answer (seeded by ``rng``), reads for ``read_s``, moves the
    cursor one box every ``move_s`` to that answer's box (for some items, one box past
    it first, then back) and confirms.

    Parameters
    ----------
    script : AnswerScript
    condition : str
        The block's condition, whose centres it answers with.
    rng : numpy.random.Generator
    """

    hint = KeyControls.hint

    def __init__(self, script: AnswerScript, condition: str, rng: np.random.Generator):
        self.script, self.condition, self.rng = script, condition, rng
        self.planned: dict[tuple[str, int], tuple[int, int | None]] = {}
        self.next_s = -math.inf
        self.current = None
        self.overshot = False

    def handle_event(self, event) -> str | None:
        return None

    def poll(self, shown: ItemShown, now_s: float) -> str | None:
        key = (shown.instrument, shown.item)
        if key != self.current:  # a new item on the screen: read it first
            self.current, self.next_s, self.overshot = key, now_s + self.script.read_s, False
        if now_s < self.next_s:
            return None
        target, past = self._plan(shown)
        if shown.cursor == past:
            self.overshot = True
        aim = target if self.overshot or past is None else past
        self.next_s = now_s + self.script.move_s
        if shown.cursor == aim:
            return "confirm" if aim == target else None
        return "right" if aim > shown.cursor else "left"

    def _plan(self, shown: ItemShown) -> tuple[int, int | None]:
        """The box this item is answered with, and the box one past it (seen from where the cursor
        is) that the answerer sets first and then corrects (None: straight to the answer)."""
        key = (shown.instrument, shown.item)
        if key not in self.planned:
            scale = shown.scale
            centre = self.script.centres[(self.condition, shown.instrument)][shown.item]
            steps = (centre - scale.lowest) / scale.step + self.script.spread_steps * self.rng.standard_normal()
            value = scale.lowest + scale.step * int(np.clip(np.rint(steps), 0, scale.positions - 1))
            target = scale.position(shown.item, value)
            beyond = target + (1 if target >= shown.cursor else -1)
            past = beyond if 0 <= beyond < shown.positions else 2 * target - beyond
            self.planned[key] = (target, past if self.rng.random() < self.script.change_share else None)
        return self.planned[key]
