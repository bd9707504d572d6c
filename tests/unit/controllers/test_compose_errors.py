"""``controllers.blocks.compose.compose`` refuses, by name, what it cannot connect."""

from __future__ import annotations

import pytest

from controllers.blocks.base import Block, gain_ss
from controllers.blocks.compose import compose

DT = 0.001


def _blk(name, inp, out):
    return Block(name, (inp,), (out,), (gain_ss(2.0, DT, inp, out, name),))


PLANT = gain_ss(1.0, DT, "drive", "y", "plant")


def test_a_chain_composes_and_redefines() -> None:
    sys = compose([_blk("a", "r", "u"), _blk("b", "u", "u"), _blk("c", "u", "drive")], PLANT, 0, ("r",), ("y", "u"))
    assert sys.D[0, 0] == pytest.approx(8.0) and sys.D[1, 0] == pytest.approx(4.0)


def test_prev_of_nothing() -> None:
    with pytest.raises(ValueError, match="'nosuch_prev' is the previous tick of 'nosuch'"):
        compose([_blk("a", "nosuch_prev", "drive")], PLANT, 0, (), ("y",))


@pytest.mark.parametrize(
    ("ins", "outs", "msg"), [(("typo",), ("y",), "unknown input"), (("r",), ("typo",), "unknown output")]
)
def test_unknown_names(ins, outs, msg) -> None:
    with pytest.raises(ValueError, match=msg):
        compose([_blk("a", "r", "drive")], PLANT, 0, ins, outs)
