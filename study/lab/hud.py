"""The participant's head-up display, drawn with pygame-ce.

One frame shows: the road strip with the car, the car ahead and the upcoming light
(its colour, the countdown to its next switch and the distance to its stop line); a
speedometer with the advised-speed marker; the advised-acceleration cue (ease off,
hold, accelerate); the trip's fuel economy; the pedals. Overlays: help, fading
notifications, pause, instruction and end-of-block screens. Fonts are pygame's bundled
default font, so no system font is needed.
"""

import math
from dataclasses import dataclass, field

import pygame

BACKGROUND = (18, 20, 26)
ROAD = (52, 55, 62)
LANE = (200, 200, 190)
TEXT = (235, 235, 235)
DIM = (150, 155, 165)
ADVICE = (255, 160, 30)
EGO = (70, 160, 255)
LEAD = (190, 190, 200)
LIGHT_COLOURS = {"red": (230, 50, 50), "green": (40, 200, 90), "none": (90, 90, 90)}
CUE_COLOURS = {"accelerate": (40, 200, 90), "hold": (220, 220, 220), "ease off": (255, 140, 40)}
HELP_LINES = ("Up / W: throttle", "Down / S: brake", "P: pause", "H: this help", "Esc: end the session",
              "Follow the orange marker on the speedometer and the cue above it.")
VIEW_BEHIND_M, VIEW_AHEAD_M = 40.0, 260.0
KMH_PER_MPS = 3.6
GAUGE_MAX_KMH = 90.0


@dataclass
class HudState:
    """Everything one frame shows."""

    block: str = ""
    condition: str = "passive"
    remaining_s: float = 0.0
    speed_mps: float = 0.0
    advised_speed_mps: float | None = None
    cue: str | None = None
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


class Hud:
    """Draws :class:`HudState` into a pygame window (or the dummy video driver's surface).

    Parameters
    ----------
    size : (int, int)
        Window size in pixels.
    fullscreen : bool
    """

    def __init__(self, size: tuple[int, int] = (1280, 720), fullscreen: bool = False):
        pygame.init()
        flags = pygame.FULLSCREEN if fullscreen else 0
        self.screen = pygame.display.set_mode(size, flags)
        pygame.display.set_caption("driverloop")
        self.width, self.height = self.screen.get_size()
        scale = self.height / 720.0
        self.font = {name: pygame.font.Font(None, max(12, int(px * scale)))
                     for name, px in (("small", 24), ("normal", 32), ("large", 56), ("huge", 96))}

    def text(self, words: str, size: str, colour, centre=None, topleft=None, alpha: int = 255) -> pygame.Rect:
        image = self.font[size].render(words, True, colour)
        if alpha < 255:
            image.set_alpha(alpha)
        rect = image.get_rect(center=centre) if centre else image.get_rect(topleft=topleft)
        self.screen.blit(image, rect)
        return rect

    def draw(self, state: HudState) -> None:
        self.screen.fill(BACKGROUND)
        self._top_bar(state)
        self._road(state)
        self._speedometer(state)
        self._cue(state)
        self._light_panel(state)
        self._pedals(state)
        self._notifications(state)
        if state.show_help:
            self._panel("Keys", HELP_LINES)
        if state.paused:
            self._panel("Paused", (state.paused,))

    def present(self) -> None:
        pygame.display.flip()

    def _top_bar(self, s: HudState) -> None:
        self.text(f"{s.block}", "normal", TEXT, topleft=(24, 16))
        minutes, seconds = divmod(max(int(s.remaining_s), 0), 60)
        self.text(f"{minutes}:{seconds:02d} left", "normal", DIM, centre=(self.width // 2, 30))
        mpg = "-" if s.mpg is None or not math.isfinite(s.mpg) else f"{s.mpg:.1f}"
        self.text(f"trip {mpg} mpg", "normal", TEXT, topleft=(self.width - 230, 16))

    def _road(self, s: HudState) -> None:
        top, height = int(self.height * 0.12), int(self.height * 0.26)
        pygame.draw.rect(self.screen, ROAD, (0, top, self.width, height))
        metres = self.width / (VIEW_BEHIND_M + VIEW_AHEAD_M)
        x_of = lambda pos: int((pos - s.position_m + VIEW_BEHIND_M) * metres)
        dash = 12.0
        first = math.floor((s.position_m - VIEW_BEHIND_M) / dash) * dash
        for k in range(int((VIEW_BEHIND_M + VIEW_AHEAD_M) / dash) + 2):
            x = x_of(first + k * dash)
            pygame.draw.rect(self.screen, LANE, (x, top + height // 2 - 2, int(dash * metres / 2), 4))
        car_length, car_height = max(int(4.5 * metres), 44), int(height * 0.26)
        if s.light_position_m is not None and s.light_position_m - s.position_m < VIEW_AHEAD_M:
            x = x_of(s.light_position_m)
            colour = LIGHT_COLOURS.get(s.light_phase, LIGHT_COLOURS["none"])
            pygame.draw.rect(self.screen, colour, (x - 4, top, 8, height))
            pygame.draw.circle(self.screen, colour, (x, top - 22), 16)
            if s.light_countdown_s is not None:
                self.text(f"{s.light_countdown_s:.0f} s", "normal", colour, centre=(x + 52, top - 22))
        lane_y = top + height // 2 + (height // 2 - car_height) // 2
        if s.lead_position_m is not None:
            self._car(x_of(s.lead_position_m), lane_y, car_length, car_height, LEAD)
        self._car(x_of(s.position_m), lane_y, car_length, car_height, EGO)

    def _car(self, front_x: int, y: int, length: int, height: int, colour) -> None:
        """A car to the road's scale (at least 44 px long), its front at ``front_x``."""
        pygame.draw.rect(self.screen, colour, (front_x - length, y, length, height), border_radius=5)

    def _speedometer(self, s: HudState) -> None:
        cx, cy, r = int(self.width * 0.22), int(self.height * 0.68), int(self.height * 0.22)
        pygame.draw.arc(self.screen, DIM, (cx - r, cy - r, 2 * r, 2 * r), 0, math.pi, 6)
        angle = lambda kmh: math.pi * (1.0 - min(max(kmh, 0.0), GAUGE_MAX_KMH) / GAUGE_MAX_KMH)
        point = lambda a, rr: (cx + rr * math.cos(a), cy - rr * math.sin(a))
        for kmh in range(0, int(GAUGE_MAX_KMH) + 1, 10):
            a = angle(kmh)
            pygame.draw.line(self.screen, DIM, point(a, r - 14), point(a, r), 3)
            self.text(str(kmh), "small", DIM, centre=point(a, r - 32))
        if s.advised_speed_mps is not None:
            a = angle(s.advised_speed_mps * KMH_PER_MPS)
            pygame.draw.line(self.screen, ADVICE, point(a, r - 26), point(a, r + 20), 12)
        a = angle(s.speed_mps * KMH_PER_MPS)
        pygame.draw.line(self.screen, TEXT, (cx, cy), point(a, r - 18), 5)
        pygame.draw.circle(self.screen, TEXT, (cx, cy), 9)
        self.text(f"{s.speed_mps * KMH_PER_MPS:.0f} km/h", "large", TEXT, centre=(cx, cy + 44))
        if s.advised_speed_mps is not None:
            self.text(f"advised {s.advised_speed_mps * KMH_PER_MPS:.0f} km/h", "normal", ADVICE,
                      centre=(cx, cy + 92))

    def _cue(self, s: HudState) -> None:
        cx, cy = self.width // 2, int(self.height * 0.60)
        if s.cue is None:
            self.text("no advice in this block", "normal", DIM, centre=(cx, cy))
            return
        colour = CUE_COLOURS[s.cue]
        symbol = {"accelerate": "^", "hold": "=", "ease off": "v"}[s.cue]
        self.text(symbol, "huge", colour, centre=(cx, cy - 36))
        self.text(s.cue.upper(), "large", colour, centre=(cx, cy + 30))

    def _light_panel(self, s: HudState) -> None:
        cx, cy = int(self.width * 0.80), int(self.height * 0.70)
        colour = LIGHT_COLOURS.get(s.light_phase, LIGHT_COLOURS["none"])
        pygame.draw.circle(self.screen, colour, (cx, cy - 40), 44)
        label = s.light_phase.upper() if s.light_phase != "none" else "NO LIGHT"
        if s.light_countdown_s is not None:
            label += f"  {s.light_countdown_s:.0f} s"
        self.text(label, "large", colour, centre=(cx, cy + 34))
        if s.light_position_m is not None:
            self.text(f"{s.light_position_m - s.position_m:.0f} m to the stop line", "normal", TEXT,
                      centre=(cx, cy + 80))

    def _pedals(self, s: HudState) -> None:
        base, height = int(self.height * 0.95), int(self.height * 0.25)
        for i, (name, value, colour) in enumerate((("brake", s.brake, (230, 80, 80)),
                                                   ("throttle", s.throttle, (80, 200, 120)))):
            x = self.width - 90 + i * 40
            pygame.draw.rect(self.screen, DIM, (x, base - height, 24, height), 2)
            filled = int(height * min(max(value, 0.0), 1.0))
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
