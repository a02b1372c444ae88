"""Questionnaires on the HUD after a block: one item at a time, a cursor moved and confirmed.

A :class:`Questionnaire` is the answering of the protocol's instruments
(:mod:`study.instruments`) after one block. Each item shows its question, the words at the
two ends of its scale and a row of boxes with a cursor, which starts on the middle box. The
participant moves the cursor (``left``, ``right``), confirms the box (``confirm``) and may
go back to the item before (``back``) to change it; the questionnaire is done when the
last item is confirmed. What a screen shows is an :class:`ItemShown`, which is all a
scripted answerer perceives (:mod:`study.lab.answering`) and all :func:`draw_item` draws.

:func:`ask` runs the questionnaire in the HUD's window, paced by the wall clock when a
person answers and by simulated frames when a scripted answerer does.
"""

import time
from dataclasses import dataclass
from pathlib import Path

import pygame

from study.instruments import INSTRUMENTS, Instrument
from study.lab.hud import ADVICE as CURSOR
from study.lab.hud import BACKGROUND, DIM, TEXT

INTENTS = ("left", "right", "confirm", "back")
"""What a participant can do on a questionnaire screen."""
BOX = (90, 96, 110)
"""An unchosen box; the chosen one has the advice's colour, and the text is the HUD's."""


@dataclass(frozen=True)
class ItemShown:
    """One item as the screen shows it.

    Attributes
    ----------
    instrument : str
        The instrument's id.
    item : int
        Which item (from 0), of ``items``.
    items : int
    cursor : int
        The box the cursor is on (0: the left end), of ``positions``.
    positions : int
    """

    instrument: str
    item: int
    items: int
    cursor: int
    positions: int

    @property
    def scale(self) -> Instrument:
        return INSTRUMENTS[self.instrument]


@dataclass(frozen=True)
class ItemAnswer:
    """One confirmed answer (a row of the run's ``_answers.tsv``, docs/recording.md §8).

    Attributes
    ----------
    instrument : str
    item : int
        The item's number, from 1 as the instrument counts them.
    column : str
        The item's column in the phenotype table.
    position : int
        The box confirmed, from 0 at the left end.
    value : int
        Its coded value (:meth:`study.instruments.Instrument.value`).
    onset_s : float
        When it was confirmed, since the questionnaire began (s).
    response_time_s : float
        From the item's showing (the last time, if the participant went back to it) to its confirmation (s).
    moves : int
        How often the cursor moved on this item, changes after going back included.
    answered_at : str
        The wall-clock time of the confirmation (ISO 8601).
    """

    instrument: str
    item: int
    column: str
    position: int
    value: int
    onset_s: float
    response_time_s: float
    moves: int
    answered_at: str


class Questionnaire:
    """The answering of ``instruments`` (ids), item after item.

    Parameters
    ----------
    instruments : sequence of str
    now_s : float
        The time it begins (s, on the clock :meth:`apply` is given).
    """

    def __init__(self, instruments, now_s: float = 0.0):
        self.items = [(INSTRUMENTS[i], k) for i in instruments for k in range(len(INSTRUMENTS[i].items))]
        self.start_s = now_s
        self.index = 0
        self.cursors = [scale.start_position for scale, _ in self.items]
        self.moves = [0] * len(self.items)
        self.answers: dict[int, ItemAnswer] = {}
        self.shown_at_s = now_s

    @property
    def done(self) -> bool:
        return self.index >= len(self.items)

    def shown(self) -> ItemShown:
        """The item on the screen now."""
        scale, k = self.items[self.index]
        return ItemShown(scale.id, k, len(scale.items), self.cursors[self.index], scale.positions)

    def apply(self, intent: str, now_s: float) -> None:
        """Move the cursor, confirm the item or go back one (``intent``, one of :data:`INTENTS`)."""
        if self.done:
            return
        i, scale = self.index, self.items[self.index][0]
        if intent in ("left", "right"):
            moved = min(max(self.cursors[i] + (1 if intent == "right" else -1), 0), scale.positions - 1)
            self.moves[i] += moved != self.cursors[i]
            self.cursors[i] = moved
        elif intent == "confirm":
            k = self.items[i][1]
            self.answers[i] = ItemAnswer(scale.id, k + 1, scale.items[k].column, self.cursors[i],
                                         scale.value(k, self.cursors[i]), now_s - self.start_s,
                                         now_s - self.shown_at_s, self.moves[i], time.strftime("%Y-%m-%dT%H:%M:%S%z"))
            self.index, self.shown_at_s = i + 1, now_s
        elif intent == "back" and i > 0:
            self.index, self.shown_at_s = i - 1, now_s

    def result(self) -> tuple[ItemAnswer, ...]:
        """Every answer, in item order (once :attr:`done`)."""
        return tuple(self.answers[i] for i in range(len(self.items)))


@dataclass(frozen=True)
class Pace:
    """How a questionnaire's time passes: the wall clock (a person) or simulated frames (a script).

    Attributes
    ----------
    realtime : bool
    frame_rate : float
        Frames per second, drawn or simulated.
    """

    realtime: bool
    frame_rate: float


MAX_SIMULATED_S = 3600.0
"""The longest a scripted answerer may take over one questionnaire (simulated s)."""


def ask(hud, instruments, controls, pace: Pace, render: bool, screenshot: Path | None = None
        ) -> tuple[ItemAnswer, ...] | None:
    """Run the questionnaire of ``instruments`` on ``hud`` until its last item is confirmed.

    Parameters
    ----------
    hud : study.lab.hud.Hud
    instruments : sequence of str
    controls : study.lab.answering.Controls
        Turns the participant's keys, joystick or pedals (or a script) into intents.
    pace : Pace
    render : bool
        Draw the screens (a person must see them; a scripted answerer reads :class:`ItemShown`).
    screenshot : Path, optional
        Save the first showing of each item as ``<screenshot>_<instrument>_<item>.png``.

    Returns
    -------
    tuple of ItemAnswer, or None
        None if the participant pressed Esc or closed the window: the session ends.
    """
    clock = pygame.time.Clock()
    started = time.monotonic()
    now_s = 0.0
    questionnaire = Questionnaire(instruments, now_s)
    saved = set()
    while not questionnaire.done:
        shown = questionnaire.shown()
        if render:
            draw_item(hud, shown, controls.hint)
            hud.present()
            if screenshot is not None and (shown.instrument, shown.item) not in saved:
                saved.add((shown.instrument, shown.item))
                screenshot.parent.mkdir(parents=True, exist_ok=True)
                pygame.image.save(hud.screen, f"{screenshot}_{shown.instrument}_{shown.item + 1}.png")
        intents = []
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                return None
            intents.append(controls.handle_event(event))
        intents.append(controls.poll(shown, now_s))
        for intent in filter(None, intents):
            questionnaire.apply(intent, now_s)
        if pace.realtime:
            clock.tick(pace.frame_rate)
            now_s = time.monotonic() - started
        else:
            now_s += 1.0 / pace.frame_rate
            if now_s > MAX_SIMULATED_S:
                raise RuntimeError(f"a scripted answerer took over {MAX_SIMULATED_S:g} s on {shown.instrument}")
    return questionnaire.result()


def draw_item(hud, shown: ItemShown, hint: str) -> None:
    """Draw one item: the instrument, the question, the row of boxes with the cursor, the end
    words, and ``hint``, how to answer with the participant's controls."""
    scale, item = shown.scale, shown.scale.items[shown.item]
    w, h = hud.width, hud.height
    hud.screen.fill(BACKGROUND)
    hud.text(scale.title, "large", TEXT, centre=(w // 2, int(h * 0.12)))
    hud.text(f"{shown.item + 1} of {shown.items}", "small", DIM, centre=(w // 2, int(h * 0.2)))
    hud.text(item.prompt, "normal", TEXT, centre=(w // 2, int(h * 0.34)))
    row_w = int(w * 0.5)
    box = max(8, min(int(h * 0.09), row_w // shown.positions - 4))
    gap = (row_w - box * shown.positions) / max(shown.positions - 1, 1)
    left, y = (w - row_w) // 2, int(h * 0.5)
    for k in range(shown.positions):
        rect = pygame.Rect(int(left + k * (box + gap)), y - box // 2, box, box)
        pygame.draw.rect(hud.screen, CURSOR if k == shown.cursor else BOX, rect, 0 if k == shown.cursor else 2,
                         border_radius=4)
    hud.text(item.left, "normal", TEXT, midright=(left - 24, y))
    hud.text(item.right, "normal", TEXT, topleft=(left + row_w + 24, y - hud.font["normal"].get_height() // 2))
    if shown.positions > 5:  # a 0-100 scale: the chosen value in words too
        hud.text(f"{scale.value(shown.item, shown.cursor)}", "normal", CURSOR, centre=(w // 2, y + box + 24))
    if shown.item == 0:
        hud.text(scale.instructions, "small", DIM, centre=(w // 2, int(h * 0.26)))
    hud.text(hint, "small", DIM, centre=(w // 2, int(h * 0.88)))
