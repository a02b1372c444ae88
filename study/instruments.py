"""The questionnaires a protocol can ask after a block, and how each is scored (docs/recording.md §8).

An :class:`Instrument` is a list of items on one response scale, with the scores the
instrument defines. Two are shipped, by id (:data:`INSTRUMENTS`):

* ``van-der-laan``: the acceptance scale of Van der Laan, Heino & De Waard (1997,
  Transportation Research Part C 5(1), 1-10). Nine bipolar items on five boxes; the
  answer to each is coded from -2 to +2 with +2 at the positive word, whichever side it
  is on (items 3, 6 and 8 have their positive word on the right, the others on the left).
  *usefulness* is the mean of items 1, 3, 5, 7 and 9, *satisfying* the mean of items 2,
  4, 6 and 8.
* ``nasa-rtlx``: the raw NASA Task Load Index (Hart & Staveland 1988; the raw form, without
  the 15 pairwise weights, Hart 2006). Six subscales, each rated from 0 to 100 in steps of
  5; the score is their mean.

The words of each item are the instruments' own (an adjective pair, a subscale's name);
the questions and instructions are driverloop's wording.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Item:
    """One item of an instrument.

    Attributes
    ----------
    column : str
        Its column in the instrument's phenotype table (``useful``, ``mental_demand``).
    prompt : str
        The question the participant reads.
    left, right : str
        The words at the two ends of its scale, as drawn.
    positive_right : bool
        The scale's high value is at the right end. For a Van der Laan item: its positive
        word is on the right (items 3, 6 and 8), so the answer is not mirrored.
    """

    column: str
    prompt: str
    left: str
    right: str
    positive_right: bool = True


@dataclass(frozen=True)
class Score:
    """A score an instrument defines: the mean of some of its items.

    Attributes
    ----------
    column : str
        Its column in the phenotype table, and the measure's name after the
        instrument's id in an analysis (``van-der-laan-usefulness``).
    description : str
    items : tuple of int
        The items it averages (indices into :attr:`Instrument.items`).
    """

    column: str
    description: str
    items: tuple[int, ...]


@dataclass(frozen=True)
class Instrument:
    """A questionnaire on one response scale.

    Attributes
    ----------
    id : str
        Its id in a protocol's ``questionnaires`` and its phenotype file's name.
    title, instructions : str
        What the first screen of the questionnaire says.
    items : tuple of Item
    lowest, highest, step : int
        The coded values of the scale's two ends (lowest at the left end of an item whose
        positive word is on the right) and the step between boxes.
    scores : tuple of Score
    source, term_url : str
        The instrument's reference, for its data dictionary.
    """

    id: str
    title: str
    instructions: str
    items: tuple[Item, ...]
    lowest: int
    highest: int
    step: int
    scores: tuple[Score, ...]
    source: str
    term_url: str

    @property
    def positions(self) -> int:
        """How many boxes each item's scale has."""
        return (self.highest - self.lowest) // self.step + 1

    @property
    def start_position(self) -> int:
        """The box the cursor starts on: the middle one."""
        return self.positions // 2

    def value(self, item: int, position: int) -> int:
        """The coded value of box ``position`` (0 at the left end) of item ``item``."""
        steps = position if self.items[item].positive_right else self.positions - 1 - position
        return self.lowest + steps * self.step

    def position(self, item: int, value: int) -> int:
        """The box of item ``item`` whose coded value is ``value`` (the inverse of :meth:`value`)."""
        steps = (value - self.lowest) // self.step
        return steps if self.items[item].positive_right else self.positions - 1 - steps

    def levels(self) -> tuple[int, ...]:
        """Every coded value an item can take, lowest first."""
        return tuple(range(self.lowest, self.highest + 1, self.step))

    def score(self, values) -> dict[str, float]:
        """The instrument's scores of one set of answers (coded values, in item order)."""
        values = np.asarray(values, dtype=float)
        return {s.column: float(values[list(s.items)].mean()) for s in self.scores}

    def measure(self, score: Score) -> str:
        """The measure's name in an analysis: ``<id>-<score>``, or the id of an instrument with one score (``nasa-rtlx``)."""
        return self.id if len(self.scores) == 1 else f"{self.id}-{score.column}"


def _pair(column: str, positive: str, negative: str, positive_right: bool) -> Item:
    left, right = (negative, positive) if positive_right else (positive, negative)
    return Item(column, "The advice I was given in this block was ...", left, right, positive_right)


VAN_DER_LAAN = Instrument(
    id="van-der-laan", title="Your view of the advice",
    instructions="Nine pairs of words follow. For each, choose the box that says best how you found the advice "
                 "in the block you just drove. Go with your first impression.",
    items=(_pair("useful", "useful", "useless", False), _pair("pleasant", "pleasant", "unpleasant", False),
           _pair("good", "good", "bad", True), _pair("nice", "nice", "annoying", False),
           _pair("effective", "effective", "superfluous", False), _pair("likeable", "likeable", "irritating", True),
           _pair("assisting", "assisting", "worthless", False), _pair("desirable", "desirable", "undesirable", True),
           _pair("raising_alertness", "raising alertness", "sleep-inducing", False)),
    lowest=-2, highest=2, step=1,
    scores=(Score("usefulness", "usefulness: the mean of items 1, 3, 5, 7 and 9 (-2 to +2)", (0, 2, 4, 6, 8)),
            Score("satisfying", "satisfying: the mean of items 2, 4, 6 and 8 (-2 to +2)", (1, 3, 5, 7))),
    source="Van der Laan, J. D., Heino, A., & De Waard, D. (1997). A simple procedure for the assessment of "
           "acceptance of advanced transport telematics. Transportation Research Part C, 5(1), 1-10.",
    term_url="https://doi.org/10.1016/S0968-090X(96)00025-3")

NASA_RTLX = Instrument(
    id="nasa-rtlx", title="How much work the block was",
    instructions="Six questions follow about the block you just drove. Rate each from very low to very high.",
    items=(Item("mental_demand", "Mental demand: how much thinking, deciding and watching did the drive take?",
                "very low", "very high"),
           Item("physical_demand", "Physical demand: how much did you have to do with your hands and feet?",
                "very low", "very high"),
           Item("temporal_demand", "Temporal demand: how hurried or rushed did the pace of the drive feel?",
                "very low", "very high"),
           Item("performance", "Performance: how well did you do what you were asked to do?",
                "perfect", "failure"),
           Item("effort", "Effort: how hard did you have to work to do as well as you did?", "very low", "very high"),
           Item("frustration", "Frustration: how irritated, stressed or annoyed were you?", "very low", "very high")),
    lowest=0, highest=100, step=5,
    scores=(Score("rtlx", "raw TLX: the mean of the six subscales (0 to 100)", (0, 1, 2, 3, 4, 5)),),
    source="Hart, S. G., & Staveland, L. E. (1988). Development of NASA-TLX (Task Load Index). Advances in "
           "Psychology, 52, 139-183; raw form: Hart, S. G. (2006), Proc. HFES 50(9), 904-908.",
    term_url="https://humansystems.arc.nasa.gov/groups/tlx/")

INSTRUMENTS = {i.id: i for i in (VAN_DER_LAAN, NASA_RTLX)}
"""The instruments a protocol may name, by id."""


def measures() -> dict[str, tuple[Instrument, Score]]:
    """Every score of every instrument by its measure's name (``van-der-laan-usefulness``, ``nasa-rtlx``)."""
    return {i.measure(s): (i, s) for i in INSTRUMENTS.values() for s in i.scores}
