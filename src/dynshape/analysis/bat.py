"""The bat and the ball of the hitting experiment: their sizes as one small value.

A planar bat is a segment of width ``bat_width`` centred at the task point; a 3-D bat is a square
paddle ``bat_width`` x ``bat_width`` x ``bat_thickness`` (docs/design.md §7). The ball is a disc
(planar) or sphere (3-D) of diameter ``ball_diameter``. The paper's sizes are the defaults.
"""

from __future__ import annotations

from dataclasses import dataclass

from dynshape import paper
from dynshape.validation import as_positive

__all__ = ["BatSize"]


@dataclass(frozen=True)
class BatSize:
    """The bat's and the ball's sizes in [m], each checked positive and finite once, here.

    Attributes
    ----------
    bat_width
        The bat's face width l_b [m] (the paper's 24 mm).
    ball_diameter
        The ball's diameter D_t [m] (the paper's 10 mm).
    bat_thickness
        The 3-D paddle's thickness [m] (2 mm; unused by a planar bat).
    """

    bat_width: float = paper.BAT_WIDTH
    ball_diameter: float = paper.BALL_DIAMETER
    bat_thickness: float = paper.PADDLE_THICKNESS

    def __post_init__(self) -> None:
        for name in ("bat_width", "ball_diameter", "bat_thickness"):
            object.__setattr__(self, name, as_positive(name, getattr(self, name)))
