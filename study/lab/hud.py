"""The participant's head-up display, drawn with pygame-ce (docs/design.md §11.1).

One frame shows the road, in one of two views (:data:`VIEWS`): from the driver's seat
(:mod:`study.lab.driver_view`: the road in perspective, the car ahead, the stop line and
signal head of the next light), or top-down, a strip with the car, the car ahead and the
upcoming light (its colour, the countdown to its next switch and the distance to its stop
line; a light beyond the strip's view is an arrow at its right edge with both). Over the
road, in either view, the head-up display: a speedometer
with the advised-speed marker, its label ("advised 45 km/h in 2 s") and, for the
followable advice, the tolerance band as a translucent arc around the marker
(docs/design.md §11.5); the cue (accelerate, hold, ease off or brake); when the protocol
asks for it, a short trace of the speeds the plan asks for; the trip's fuel economy;
the pedals. Overlays: help, fading notifications, pause, instruction and end-of-block
screens. Fonts are pygame's bundled default font, so no system font is needed.

Every number the participant reads is drawn from :meth:`HudState.display`, the
:class:`~study.lab.display.Display` rounded as drawn, so the HUD and a synthetic HUD
participant that perceives that Display see the same numbers.
"""

import math
from dataclasses import dataclass, field

import pygame

from sim.params import KMH_PER_MPS
from study.lab.display import Display
from study.lab.driver_view import DriverView
from study.recording.protocol import VIEWS

BACKGROUND = (18, 20, 26)
ROAD = (52, 55, 62)
LANE = (200, 200, 190)
TEXT = (235, 235, 235)
DIM = (150, 155, 165)
ADVICE = (255, 160, 30)
EGO = (70, 160, 255)
LEAD = (190, 190, 200)
LIGHT_COLOURS = {"red": (230, 50, 50), "green": (40, 200, 90), "none": (90, 90, 90)}
CUE_COLOURS = {"accelerate": (40, 200, 90), "hold": (220, 220, 220), "ease off": (255, 140, 40),
               "brake": (230, 60, 60)}
CUE_SYMBOLS = {"accelerate": "^", "hold": "=", "ease off": "\u2014", "brake": "v"}
"""The cue's sign: the down arrow, the brake key's, for "brake" alone; "ease off" (lift off and
coast) is a bar, so that a participant who reads the sign as a key does not brake when the
engine's drag is all the advice needs (docs/design.md §11.5)."""
CUE_CAPTIONS = {"ease off": "lift off and coast", "brake": "press the brake"}
HELP_LINES = ("Up / W: throttle", "Down / S: brake", "P: pause", "H: this help", "Esc: end the session",
              "The orange marker is the speed advised a moment ahead.",
              "Keep the needle inside its orange band, and follow the cue.",
              "  ".join(f"{cue.upper()}: {caption}." for cue, caption in CUE_CAPTIONS.items()))
VIEW_BEHIND_M, VIEW_AHEAD_M = 40.0, 260.0
"""The top-down strip's view behind and ahead of the car."""
GAUGE_MAX_KMH = 90.0
BACKING_ALPHA = 170
"""Opacity (of 255) of the pane behind the dial and the light panel in the driver's view."""
BAND_ALPHA = 130
"""Opacity (of 255) of the tolerance band drawn over the background."""
BAND_INNER_PX, BAND_OUTER_PX = 3, 24
"""The band's arc, in pixels outside the dial's radius (the dial's ticks are inside it)."""
MARKER_INNER_PX, MARKER_OUTER_PX, MARKER_WIDTH_PX = -26, 30, 12
TRACE_RANGE_KMH = 15.0
"""The plan's trace spans this much either side of the needle's speed (beyond, it runs along the edge)."""


def nearest_whole(x: float) -> int:
    """``x`` rounded to the nearest whole number, halves up (what a readout shows)."""
    return int(math.floor(x + 0.5))


def countdown_whole_s(time_to_change_s: float) -> int:
    """Whole seconds a countdown shows: the ceiling, as traffic-light countdowns do.

    It reads 1 during the last second before the switch and never 0 while the phase
    lasts; a hair above a whole second (float noise) counts as that second.
    """
    return int(math.ceil(max(time_to_change_s, 0.0) - 1e-9))


@dataclass(frozen=True)
class Gauge:
    """The speedometer's geometry: a half dial from 0 (left) to ``GAUGE_MAX_KMH`` (right).

    Attributes
    ----------
    cx, cy : int
        The needle's pivot, in screen pixels.
    r : int
        The dial's radius in pixels.
    """

    cx: int
    cy: int
    r: int

    def angle(self, kmh: float) -> float:
        """The angle (radians, counter-clockwise from the right) of ``kmh``, clamped to the dial."""
        return math.pi * (1.0 - min(max(kmh, 0.0), GAUGE_MAX_KMH) / GAUGE_MAX_KMH)

    def point(self, angle: float, radius: float) -> tuple[float, float]:
        """The screen point at ``angle`` and ``radius`` from the pivot."""
        return self.cx + radius * math.cos(angle), self.cy - radius * math.sin(angle)


@dataclass
class HudState:
    """Everything one frame shows, unrounded.

    ``advised_speed_mps`` is the marker: the followable advice's preview speed
    (:func:`study.lab.preview.advice_preview`, with ``preview_s`` and the band), or the
    legacy speed 0.5 s ahead (Eq. 1; ``preview_s`` and the band ``None``).
    ``light_position_m`` is the next stop line; ``light_countdown_s`` the time to its
    light's next switch.
    """

    block: str = ""
    condition: str = "passive"
    remaining_s: float = 0.0
    speed_mps: float = 0.0
    advised_speed_mps: float | None = None
    advised_band_low_mps: float | None = None
    advised_band_high_mps: float | None = None
    preview_s: float | None = None
    cue: str | None = None
    plan_trace_mps: tuple[float, ...] | None = None
    plan_trace_s: float | None = None
    throttle: float = 0.0
    brake: float = 0.0
    position_m: float = 0.0
    lead_position_m: float | None = None
    light_position_m: float | None = None
    light_phase: str = "none"
    light_countdown_s: float | None = None
    mpg: float | None = None
    notifications: list = field(default_factory=list)  # (text, age_s)
    show_help: bool = False
    paused: str | None = None

    def display(self) -> Display:
        """The numbers and words this frame shows, rounded exactly as the HUD draws them.

        Speeds to the nearest whole km/h (halves up), the countdown up to whole seconds
        (:func:`countdown_whole_s`), the distance to the stop line to the nearest whole
        metre; the band only when both its edges are given; pedals clamped to [0, 1].
        """
        kmh = lambda mps: None if mps is None else nearest_whole(mps * KMH_PER_MPS)
        banded = self.advised_band_low_mps is not None and self.advised_band_high_mps is not None
        return Display(
            speed_kmh=kmh(self.speed_mps), advised_kmh=kmh(self.advised_speed_mps),
            band_low_kmh=kmh(self.advised_band_low_mps) if banded else None,
            band_high_kmh=kmh(self.advised_band_high_mps) if banded else None,
            preview_s=self.preview_s, cue=self.cue,
            plan_trace_kmh=None if self.plan_trace_mps is None else tuple(kmh(x) for x in self.plan_trace_mps),
            plan_trace_s=None if self.plan_trace_mps is None else self.plan_trace_s, light_phase=self.light_phase,
            light_countdown_s=None if self.light_countdown_s is None else countdown_whole_s(self.light_countdown_s),
            light_distance_m=None if self.light_position_m is None else
            max(nearest_whole(self.light_position_m - self.position_m), 0),
            throttle=min(max(float(self.throttle), 0.0), 1.0), brake=min(max(float(self.brake), 0.0), 1.0),
            paused=bool(self.paused))


class Hud:
    """Draws :class:`HudState` into a pygame window (or the dummy video driver's surface).

    Parameters
    ----------
    size : (int, int)
        Window size in pixels.
    fullscreen : bool
    view : str
        One of :data:`VIEWS`.
    """

    def __init__(self, size: tuple[int, int] = (1280, 720), fullscreen: bool = False, view: str = "top"):
        pygame.init()
        flags = pygame.FULLSCREEN if fullscreen else 0
        self.screen = pygame.display.set_mode(size, flags)
        pygame.display.set_caption("driverloop")
        self.width, self.height = self.screen.get_size()
        scale = self.height / 720.0
        self.font = {name: pygame.font.Font(None, max(12, int(px * scale)))
                     for name, px in (("small", 24), ("normal", 32), ("large", 56), ("huge", 96))}
        self.gauge = Gauge(int(self.width * 0.22), int(self.height * 0.68), int(self.height * 0.22))
        self.road_top, self.road_height = int(self.height * 0.12), int(self.height * 0.26)
        w, h = int(self.width * 0.26), int(self.height * 0.17)
        self.trace_box = pygame.Rect((self.width - w) // 2, int(self.height * 0.76), w, h)  # the plan's, below the cue
        self.driver_view = DriverView((self.width, self.height)) if view == "driver" else None
        self.panes = self._panes() if self.driver_view is not None else []

    def text(self, words: str, size: str, colour, centre=None, topleft=None, alpha: int = 255,
             midright=None) -> pygame.Rect:
        image = self.font[size].render(words, True, colour)
        if alpha < 255:
            image.set_alpha(alpha)
        rect = image.get_rect(center=centre) if centre else image.get_rect(midright=midright) if midright \
            else image.get_rect(topleft=topleft)
        self.screen.blit(image, rect)
        return rect

    def draw(self, state: HudState) -> Display:
        """Draw one frame; returns the :class:`Display` drawn (every number on it comes from there)."""
        shown = state.display()
        if self.driver_view is None:
            self.screen.fill(BACKGROUND)
            self._road(state, shown)
        else:
            self.driver_view.draw(self.screen, state.position_m, state.lead_position_m, state.light_position_m,
                                  state.light_phase)
            self._backing()
        self._top_bar(state)
        self._speedometer(shown)
        self._cue(shown)
        self._plan_trace(shown)
        self._light_panel(shown)
        self._pedals(shown)
        self._notifications(state)
        if state.show_help:
            self._panel("Keys", HELP_LINES)
        if shown.paused:
            self._panel("Paused", (state.paused,))
        return shown

    def _backing(self) -> None:
        """Behind the dial and the light panel, a translucent dark pane, so that the road drawn
        beneath (a lane dash passing under a number) never hides what the participant reads."""
        for layer, topleft in self.panes:
            self.screen.blit(layer, topleft)

    def _panes(self) -> list:
        """The translucent panes of :meth:`_backing`, drawn once: (surface, top-left corner)."""
        g, r = self.gauge, self.gauge.r
        light_x, light_y = int(self.width * 0.80), int(self.height * 0.70)
        panes = []
        for pane in (pygame.Rect(g.cx - r - 40, g.cy - r - 40, 2 * r + 80, r + 160),
                     pygame.Rect(light_x - 170, light_y - 95, 340, 200)):
            layer = pygame.Surface(pane.size, pygame.SRCALPHA)
            pygame.draw.rect(layer, (*BACKGROUND, BACKING_ALPHA), layer.get_rect(), border_radius=18)
            panes.append((layer.convert_alpha(), pane.topleft))
        return panes

    def present(self) -> None:
        pygame.display.flip()

    def _top_bar(self, s: HudState) -> None:
        self.text(f"{s.block}", "normal", TEXT, topleft=(24, 16))
        minutes, seconds = divmod(max(int(s.remaining_s), 0), 60)
        self.text(f"{minutes}:{seconds:02d} left", "normal", DIM, centre=(self.width // 2, 30))
        mpg = "-" if s.mpg is None or not math.isfinite(s.mpg) else f"{s.mpg:.1f}"
        self.text(f"trip {mpg} mpg", "normal", TEXT, topleft=(self.width - 230, 16))

    def _road(self, s: HudState, d: Display) -> None:
        top, height = self.road_top, self.road_height
        pygame.draw.rect(self.screen, ROAD, (0, top, self.width, height))
        metres = self.width / (VIEW_BEHIND_M + VIEW_AHEAD_M)
        x_of = lambda pos: int((pos - s.position_m + VIEW_BEHIND_M) * metres)
        dash = 12.0
        first = math.floor((s.position_m - VIEW_BEHIND_M) / dash) * dash
        for k in range(int((VIEW_BEHIND_M + VIEW_AHEAD_M) / dash) + 2):
            x = x_of(first + k * dash)
            pygame.draw.rect(self.screen, LANE, (x, top + height // 2 - 2, int(dash * metres / 2), 4))
        car_length, car_height = max(int(4.5 * metres), 44), int(height * 0.26)
        colour = LIGHT_COLOURS.get(d.light_phase, LIGHT_COLOURS["none"])
        countdown = "" if d.light_countdown_s is None else f"{d.light_countdown_s} s"
        if s.light_position_m is not None and s.light_position_m - s.position_m < VIEW_AHEAD_M:
            x = x_of(s.light_position_m)
            pygame.draw.rect(self.screen, colour, (x - 4, top, 8, height))
            pygame.draw.circle(self.screen, colour, (x, top - 22), 16)
            if countdown and x + 52 <= self.width - 36:  # right of the light, or left of it at the strip's edge
                self.text(countdown, "normal", colour, centre=(x + 52, top - 22))
            elif countdown:
                self.text(countdown, "normal", colour, midright=(x - 24, top - 22))
        elif d.light_distance_m is not None:  # beyond the view: an arrow at the right edge
            self._light_arrow(colour, f"{d.light_distance_m} m" + (f"  {countdown}" if countdown else ""))
        lane_y = top + height // 2 + (height // 2 - car_height) // 2
        if s.lead_position_m is not None:
            self._car(x_of(s.lead_position_m), lane_y, car_length, car_height, LEAD)
        self._car(x_of(s.position_m), lane_y, car_length, car_height, EGO)

    def _light_arrow(self, colour, words: str) -> None:
        """The light ahead of the view: a circle and an arrow at the strip's right edge, with the words."""
        y, tip = self.road_top - 22, self.width - 6
        pygame.draw.polygon(self.screen, colour, [(tip, y), (tip - 16, y - 12), (tip - 16, y + 12)])
        pygame.draw.circle(self.screen, colour, (tip - 36, y), 12)
        self.text(words, "normal", colour, midright=(tip - 56, y))

    def _car(self, front_x: int, y: int, length: int, height: int, colour) -> None:
        """A car to the road's scale (at least 44 px long), its front at ``front_x``."""
        pygame.draw.rect(self.screen, colour, (front_x - length, y, length, height), border_radius=5)

    def _speedometer(self, d: Display) -> None:
        g = self.gauge
        cx, cy, r = g.cx, g.cy, g.r
        pygame.draw.arc(self.screen, DIM, (cx - r, cy - r, 2 * r, 2 * r), 0, math.pi, 6)
        for kmh in range(0, int(GAUGE_MAX_KMH) + 1, 10):
            a = g.angle(kmh)
            pygame.draw.line(self.screen, DIM, g.point(a, r - 14), g.point(a, r), 3)
            self.text(str(kmh), "small", DIM, centre=g.point(a, r - 32))
        if d.band_low_kmh is not None and d.band_high_kmh is not None:
            self._band(d.band_low_kmh, d.band_high_kmh)
        if d.advised_kmh is not None:
            a = g.angle(d.advised_kmh)
            pygame.draw.line(self.screen, ADVICE, g.point(a, r + MARKER_INNER_PX), g.point(a, r + MARKER_OUTER_PX),
                             MARKER_WIDTH_PX)
        a = g.angle(d.speed_kmh)
        pygame.draw.line(self.screen, TEXT, (cx, cy), g.point(a, r - 18), 5)
        pygame.draw.circle(self.screen, TEXT, (cx, cy), 9)
        self.text(f"{d.speed_kmh} km/h", "large", TEXT, centre=(cx, cy + 44))
        if d.advised_kmh is not None:
            ahead = "" if d.preview_s is None else f" in {d.preview_s:g} s"
            self.text(f"advised {d.advised_kmh} km/h{ahead}", "normal", ADVICE, centre=(cx, cy + 92))

    def _band(self, low_kmh: int, high_kmh: int) -> None:
        """The tolerance band: a translucent arc segment just outside the dial."""
        g = self.gauge
        start, end = g.angle(high_kmh), g.angle(low_kmh)
        steps = max(2, int(math.degrees(end - start)) + 2)
        angles = [start + (end - start) * i / (steps - 1) for i in range(steps)]
        points = [g.point(a, g.r + BAND_OUTER_PX) for a in angles] + \
                 [g.point(a, g.r + BAND_INNER_PX) for a in reversed(angles)]
        left, top = math.floor(min(x for x, _ in points)), math.floor(min(y for _, y in points))
        right, bottom = math.ceil(max(x for x, _ in points)), math.ceil(max(y for _, y in points))
        layer = pygame.Surface((right - left + 1, bottom - top + 1), pygame.SRCALPHA)
        pygame.draw.polygon(layer, (*ADVICE, BAND_ALPHA), [(x - left, y - top) for x, y in points])
        self.screen.blit(layer, (left, top))

    def _cue(self, d: Display) -> None:
        cx, cy = self.width // 2, int(self.height * 0.60)
        if d.cue is None:
            self.text("no advice in this block", "normal", DIM, centre=(cx, cy))
            return
        colour = CUE_COLOURS[d.cue]
        symbol = CUE_SYMBOLS[d.cue]
        self.text(symbol, "huge", colour, centre=(cx, cy - 36))
        self.text(d.cue.upper(), "large", colour, centre=(cx, cy + 30))
        if d.cue in CUE_CAPTIONS:
            self.text(CUE_CAPTIONS[d.cue], "normal", colour, centre=(cx, cy + 72))

    def _plan_trace(self, d: Display) -> None:
        """The plan's speeds ahead: a line from now (left) to ``plan_trace_s`` on (right), on a
        fixed scale of ±``TRACE_RANGE_KMH`` about the needle (a white dot), so that its slope
        reads the same on every frame."""
        if d.plan_trace_kmh is None:
            return
        left, top, w, h = self.trace_box
        pygame.draw.rect(self.screen, DIM, self.trace_box, 1)
        mid = top + h / 2
        y_of = lambda kmh: mid - max(-1.0, min(1.0, (kmh - d.speed_kmh) / TRACE_RANGE_KMH)) * (h / 2 - 4)
        n = len(d.plan_trace_kmh)
        points = [(left + 4 + (w - 8) * i / (n - 1), y_of(kmh)) for i, kmh in enumerate(d.plan_trace_kmh)]
        pygame.draw.lines(self.screen, ADVICE, False, points, 4)
        pygame.draw.circle(self.screen, TEXT, (left + 4, int(mid)), 6)
        self.text(f"the plan, next {d.plan_trace_s:g} s", "small", ADVICE, centre=(self.width // 2, top - 14))
        self.text(f"+{TRACE_RANGE_KMH:g}", "small", DIM, midright=(left - 6, top + 10))
        self.text(f"-{TRACE_RANGE_KMH:g} km/h", "small", DIM, midright=(left - 6, top + h - 10))

    def _light_panel(self, d: Display) -> None:
        cx, cy = int(self.width * 0.80), int(self.height * 0.70)
        colour = LIGHT_COLOURS.get(d.light_phase, LIGHT_COLOURS["none"])
        pygame.draw.circle(self.screen, colour, (cx, cy - 40), 44)
        label = d.light_phase.upper() if d.light_phase != "none" else "NO LIGHT"
        if d.light_countdown_s is not None:
            label += f"  {d.light_countdown_s} s"
        self.text(label, "large", colour, centre=(cx, cy + 34))
        if d.light_distance_m is not None:
            self.text(f"{d.light_distance_m} m to the stop line", "normal", TEXT, centre=(cx, cy + 80))

    def _pedals(self, d: Display) -> None:
        base, height = int(self.height * 0.95), int(self.height * 0.25)
        for i, (name, value, colour) in enumerate((("brake", d.brake, (230, 80, 80)),
                                                   ("throttle", d.throttle, (80, 200, 120)))):
            x = self.width - 90 + i * 40
            pygame.draw.rect(self.screen, DIM, (x, base - height, 24, height), 2)
            filled = int(height * value)
            pygame.draw.rect(self.screen, colour, (x + 3, base - filled, 18, filled))
            self.text(name[0].upper(), "small", DIM, centre=(x + 12, base + 14))

    def _notifications(self, s: HudState) -> None:
        for i, (words, age) in enumerate(s.notifications[-3:]):
            alpha = int(255 * max(0.0, 1.0 - age / 3.0))
            self.text(words, "normal", ADVICE, centre=(self.width // 2, int(self.height * 0.45) + 34 * i),
                      alpha=alpha)

    def _panel(self, title: str, lines) -> None:
        overlay = pygame.Surface((self.width, self.height), pygame.SRCALPHA)
        overlay.fill((0, 0, 0, 190))
        self.screen.blit(overlay, (0, 0))
        y = self.height // 2 - 30 * (len(lines) + 1)
        self.text(title, "large", TEXT, centre=(self.width // 2, y))
        for i, line in enumerate(lines):
            self.text(line, "normal", TEXT, centre=(self.width // 2, y + 60 + 38 * i))

    def screen_with_text(self, title: str, lines, footer: str) -> None:
        """An instruction or end-of-block screen."""
        self.screen.fill(BACKGROUND)
        self._panel(title, list(lines) + ["", footer])
