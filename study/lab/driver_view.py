"""The road from the driver's seat: an exact pinhole projection of the flat, straight corridor.

The camera sits at the driver's eye, :data:`EYE_HEIGHT_M` above the road, in the middle of
the lane and :data:`EYE_BEHIND_FRONT_M` behind the car's front bumper, looking along the
road with a horizontal field of view of :data:`FIELD_OF_VIEW_DEG`. A point ``x`` metres to
the right of the lane's centre, ``y`` metres above the road and ``z`` metres ahead of the
eye is drawn at ``(cx + f x / z, horizon + f (EYE_HEIGHT_M - y) / z)`` with ``f = (W / 2) /
tan(fov / 2)``: nothing else is scaled, so the car ahead is drawn at its true size and
distance, and the gap and the stop line read as they would through a windscreen.

The one exception is the signal head, drawn :data:`SIGNAL_ENLARGEMENT` times its true
size about its true place (docs/design.md §11.10): at true scale its 0.3 m lamp is 3 px at
100 m and under 1 px at 500 m, so that the light's colour could not be read until the
last 100-150 m. The HUD's light panel carries the phase, countdown and distance anyway.

The scene is drawn from :class:`study.lab.hud.HudState`'s unrounded positions (a picture,
not a number the participant reads); every number drawn over it comes from the
:class:`~study.lab.display.Display`, as in the top-down view.
"""

import math

import pygame

EYE_HEIGHT_M = 1.2
"""The driver's eye above the road (a passenger car's, 1.1-1.3 m)."""
EYE_BEHIND_FRONT_M = 2.0
"""The eye behind the car's front bumper, where driverloop measures a car's position."""
FIELD_OF_VIEW_DEG = 60.0
"""Horizontal field of view of one monitor at a desk (the anchors' 1280 px at 60 deg: f = 1109 px)."""
HORIZON_SHARE = 0.36
"""The horizon's height on the screen, from the top (the HUD's widgets sit below it)."""
NEAR_M, FAR_M = 1.0, 3000.0
"""The nearest and farthest road drawn ahead of the eye."""
LANE_M = 3.5
"""Lane width: the car's lane and the oncoming one to its left."""
LINE_M = 0.15
"""Width of the edge lines and of the centre line's dashes."""
DASH_M, DASH_PERIOD_M = 3.0, 12.0
"""The centre line: 3 m dashes every 12 m, fixed to the road, so they move with the car's speed."""
DASHES_UP_TO_M = 200.0
"""Dashes are drawn this far ahead: beyond it one is under a pixel tall (f EYE_HEIGHT_M DASH_M / z^2)."""
STOP_LINE_DEPTH_M = 0.5
CAR_WIDTH_M, CAR_HEIGHT_M, CAR_LENGTH_M = 1.8, 1.5, 4.5
"""The car ahead's rear face, and its length behind its front (driverloop's vehicle length)."""
SIGNAL_X_M, SIGNAL_HEIGHT_M = LANE_M / 2 + 1.0, 4.5
"""The signal head: beside the lane on the right, its bottom this high, at the stop line."""
SIGNAL_LAMP_M = 0.3
"""A lamp's true diameter; the head is three lamps tall and one (plus a rim) wide."""
SIGNAL_ENLARGEMENT = 4.0
"""How many times its true size the signal head is drawn (module docstring)."""

SKY = (24, 30, 44)
GROUND = (34, 40, 34)
ASPHALT = (58, 60, 66)
PAINT = (215, 215, 205)
CAR_BODY = (150, 152, 160)
CAR_GLASS = (60, 70, 84)
TAIL_LIGHT = (200, 40, 40)
SIGNAL_BODY = (28, 28, 30)
LAMP_OFF = (60, 60, 60)
LAMPS = {"red": 0, "amber": 1, "green": 2}
LAMP_ON = {"red": (240, 50, 50), "green": (40, 220, 100)}


class DriverView:
    """Projects the corridor onto a screen of ``size`` pixels (module docstring)."""

    def __init__(self, size: tuple[int, int]):
        self.width, self.height = size
        self.cx = self.width / 2.0
        self.horizon = self.height * HORIZON_SHARE
        self.f = (self.width / 2.0) / math.tan(math.radians(FIELD_OF_VIEW_DEG) / 2.0)

    def project(self, x_m: float, y_m: float, z_m: float) -> tuple[float, float]:
        """The screen point of (x right, y up, z ahead of the eye), in pixels; z > 0."""
        return self.cx + self.f * x_m / z_m, self.horizon + self.f * (EYE_HEIGHT_M - y_m) / z_m

    def draw(self, screen: pygame.Surface, position_m: float, lead_position_m: float | None,
             light_position_m: float | None, light_phase: str) -> None:
        """The scene at the car's ``position_m`` (its front): sky, road, the centre line's dashes,
        the stop line and signal head of the next light, and the car ahead."""
        eye = position_m - EYE_BEHIND_FRONT_M
        screen.fill(SKY, (0, 0, self.width, math.ceil(self.horizon)))
        screen.fill(GROUND, (0, math.floor(self.horizon), self.width, self.height))
        self._flat(screen, ASPHALT, -1.5 * LANE_M, LANE_M / 2, NEAR_M, FAR_M)
        for x in (LANE_M / 2, -1.5 * LANE_M):  # the edge lines
            self._flat(screen, PAINT, x - LINE_M / 2, x + LINE_M / 2, NEAR_M, FAR_M)
        first = math.floor((eye + NEAR_M) / DASH_PERIOD_M) * DASH_PERIOD_M
        for k in range(int(DASHES_UP_TO_M / DASH_PERIOD_M) + 1):
            z = first + k * DASH_PERIOD_M - eye
            self._flat(screen, PAINT, -LANE_M / 2 - LINE_M / 2, -LANE_M / 2 + LINE_M / 2, z, z + DASH_M)
        if light_position_m is not None and light_position_m - eye > NEAR_M:
            z = light_position_m - eye
            self._flat(screen, PAINT, -LANE_M / 2, LANE_M / 2, z, z + STOP_LINE_DEPTH_M)
            self._signal(screen, z, light_phase)
        if lead_position_m is not None and lead_position_m - CAR_LENGTH_M - eye > NEAR_M:
            self._car_ahead(screen, lead_position_m - CAR_LENGTH_M - eye)

    def _flat(self, screen, colour, x_left_m: float, x_right_m: float, z_near_m: float, z_far_m: float) -> None:
        """A strip of the road's surface between two lateral offsets and two distances."""
        z_near, z_far = max(z_near_m, NEAR_M), min(z_far_m, FAR_M)
        if z_far <= z_near:
            return
        corners = [self.project(x_left_m, 0.0, z_near), self.project(x_right_m, 0.0, z_near),
                   self.project(x_right_m, 0.0, z_far), self.project(x_left_m, 0.0, z_far)]
        pygame.draw.polygon(screen, colour, corners)

    def _signal(self, screen, z_m: float, phase: str) -> None:
        """The signal head on its pole at the stop line, enlarged about its true place."""
        k = SIGNAL_ENLARGEMENT
        lamp = SIGNAL_LAMP_M * k
        x0, bottom = self.project(SIGNAL_X_M, 0.0, z_m)
        top_x, top_y = self.project(SIGNAL_X_M, SIGNAL_HEIGHT_M, z_m)
        pygame.draw.line(screen, SIGNAL_BODY, (x0, bottom), (top_x, top_y), max(1, round(self.f * 0.12 / z_m)))
        scale = self.f / z_m  # pixels per metre at the head's distance
        width, height = max(2.0, 1.3 * lamp * scale), max(4.0, 3.3 * lamp * scale)
        body = pygame.Rect(0, 0, round(width), round(height))
        body.midbottom = (round(top_x), round(top_y))
        pygame.draw.rect(screen, SIGNAL_BODY, body)
        radius = max(1, round(lamp * scale / 2))
        for name, index in LAMPS.items():
            centre = (body.centerx, round(body.top + height * (0.5 + index) / 3))
            pygame.draw.circle(screen, LAMP_ON.get(name, LAMP_OFF) if name == phase else LAMP_OFF, centre, radius)

    def _car_ahead(self, screen, z_m: float) -> None:
        """The rear of the car ahead, at its true size: body, rear window and tail lights."""
        left, bottom = self.project(-CAR_WIDTH_M / 2, 0.0, z_m)
        right, top = self.project(CAR_WIDTH_M / 2, CAR_HEIGHT_M, z_m)
        body = pygame.Rect(round(left), round(top), max(1, round(right - left)), max(1, round(bottom - top)))
        pygame.draw.rect(screen, CAR_BODY, body, border_radius=max(0, body.width // 12))
        glass = pygame.Rect(body.left + body.width // 8, body.top + body.height // 10, body.width * 3 // 4,
                            body.height * 3 // 10)
        pygame.draw.rect(screen, CAR_GLASS, glass)
        lamp_w, lamp_h = max(1, body.width // 7), max(1, body.height // 8)
        lamp_y = body.top + body.height * 11 // 20
        for x in (body.left + body.width // 20, body.right - body.width // 20 - lamp_w):
            pygame.draw.rect(screen, TAIL_LIGHT, (x, lamp_y, lamp_w, lamp_h))
