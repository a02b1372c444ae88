"""The HUD's cue: accelerate, hold, ease off or brake (docs/design.md §11.5).

The followable advice's cue (:class:`Cue`) compares a speed with the preview's band
(:mod:`study.lab.preview`): below the band it says accelerate, above it ease off,
inside it hold. The speed is the one the car heads for by the marker's time
(:meth:`study.lab.advice_shown.AdviceShown.cue_at`). Once on, accelerate (ease off)
stays until the speed is back ``hysteresis_kmh`` inside the band's lower (upper) edge,
and no cue replaces another sooner than ``min_hold_s`` after the last change, so a speed
wavering at an edge does not make the cue flicker faster than a person can respond to it.

The legacy cue (:func:`legacy_cue`) compares the applied control with the advised one
(hold within ``CUE_BAND_MPS2``), every frame, without hysteresis.

Above the band, the cue tells coasting from braking (:func:`ease_off_or_brake`): "ease
off" (lift off and coast) when the engine's drag alone brings the speed back inside the
band by the marker's time, "brake" when it does not. The HUD draws the down arrow, the
brake key's, for "brake" only.
"""

from sim.validation import require
from study.lab.preview import KMH_PER_MPS, Preview

CUE_BAND_MPS2 = 0.15
"""Legacy cue: applied control within this of the advice reads as "hold"."""
CUES = ("accelerate", "hold", "ease off", "brake")
SLOWING = ("ease off", "brake")
"""The cues that ask for less speed: nobody accelerates on them."""


def legacy_cue(applied_mps2: float, advised_mps2: float | None) -> str | None:
    """Today's cue: the applied control against the advised one.

    Parameters
    ----------
    applied_mps2 : float
        The control the participant applies now.
    advised_mps2 : float or None
        The step's advice u(k); ``None`` without advice.

    Returns
    -------
    str or None
        ``ease off`` above ``advised + CUE_BAND_MPS2`` (``brake`` when the advice itself
        is below ``-CUE_BAND_MPS2``: it needs more than the engine's drag),
        ``accelerate`` below ``advised - CUE_BAND_MPS2``, else ``hold``; ``None``
        without advice.
    """
    if advised_mps2 is None:
        return None
    if applied_mps2 > advised_mps2 + CUE_BAND_MPS2:
        return "brake" if advised_mps2 < -CUE_BAND_MPS2 else "ease off"
    if applied_mps2 < advised_mps2 - CUE_BAND_MPS2:
        return "accelerate"
    return "hold"


def ease_off_or_brake(cue: str | None, coasting_mps: float, preview: Preview) -> str | None:
    """The cue with "ease off" told apart from braking.

    Parameters
    ----------
    cue : str or None
        The band's cue (:meth:`Cue.update`).
    coasting_mps : float
        The speed the car would have at the marker's time coasting from now (no throttle,
        no brake: the engine's drag alone, Eq. 1).
    preview : Preview
        The band the cue judges against.

    Returns
    -------
    str or None
        ``brake`` for an ``ease off`` that coasting would not bring inside the band
        (``coasting_mps`` above its top), otherwise ``cue`` as it is.
    """
    if cue == "ease off" and coasting_mps > preview.band_high_mps:
        return "brake"
    return cue


class Cue:
    """The followable advice's cue, with hysteresis and a minimum hold time.

    Parameters
    ----------
    hysteresis_kmh : float
        How far back inside the band the speed must come before accelerate or ease off
        gives way (capped at the band's half width, so the point is inside the band).
        The default is the readout's resolution: a speed that wavers by less than one
        displayed km/h around an edge cannot switch the cue back and forth.
    min_hold_s : float
        No cue replaces another sooner than this after the last change: two control
        steps, about the time a person needs to see a new cue and act on it.
    """

    def __init__(self, hysteresis_kmh: float = 1.0, min_hold_s: float = 1.0):
        require(hysteresis_kmh >= 0, "hysteresis_kmh", "a number >= 0", hysteresis_kmh)
        require(min_hold_s >= 0, "min_hold_s", "a number >= 0", min_hold_s)
        self.hysteresis_mps = hysteresis_kmh / KMH_PER_MPS
        self.min_hold_s = min_hold_s
        self.reset()

    def reset(self) -> None:
        """Forget the current cue (a new block)."""
        self.current: str | None = None
        self.changed_s: float | None = None

    def update(self, speed_mps: float, preview: Preview | None, time_s: float) -> str | None:
        """The cue to show now.

        Parameters
        ----------
        speed_mps : float
            The car's speed.
        preview : Preview or None
            The advice's band; ``None`` without advice (the cue is then ``None`` and
            forgotten, so the next preview's cue shows at once).
        time_s : float
            The current time; calls come in time order.

        Returns
        -------
        str or None
            ``accelerate``, ``hold`` or ``ease off``.
        """
        if preview is None:
            self.reset()
            return None
        wanted = self._wanted(speed_mps, preview)
        if wanted != self.current and (self.changed_s is None or time_s - self.changed_s >= self.min_hold_s):
            self.current, self.changed_s = wanted, time_s
        return self.current

    def _wanted(self, v: float, p: Preview) -> str:
        """The cue the speed calls for, given the one shown (the hysteresis)."""
        inside = min(self.hysteresis_mps, 0.5 * (p.band_high_mps - p.band_low_mps))
        if self.current == "accelerate" and v < p.band_low_mps + inside:
            return "accelerate"
        if self.current == "ease off" and v > p.band_high_mps - inside:
            return "ease off"
        if v < p.band_low_mps:
            return "accelerate"
        if v > p.band_high_mps:
            return "ease off"
        return "hold"
