"""Compose the linear faces of blocks into one system by signal name (``control.interconnect``).

The rules (``docs/architecture.md``): a block input takes the latest signal of that name
produced before it (the plant's outputs count as produced first); a block output that
reuses a name redefines the signal for the blocks after it; ``X_prev`` is ``X`` delayed
one tick; the plant's inputs take the final signals; a name no block produces is an
external input.
"""

from __future__ import annotations

import warnings

import control

from controllers.blocks.base import Block

__all__ = ["compose"]


def _relabel(sys: control.StateSpace, inputs: list[str], outputs: list[str], name: str) -> control.StateSpace:
    return control.ss(sys.A, sys.B, sys.C, sys.D, sys.dt, inputs=inputs, outputs=outputs, name=name)


def compose(
    blocks: tuple[Block, ...] | list[Block],
    plant: control.StateSpace,
    axis: int,
    inputs: tuple[str, ...],
    outputs: tuple[str, ...],
    *,
    input_names: tuple[str, ...] | None = None,
    output_names: tuple[str, ...] | None = None,
) -> control.StateSpace:
    """Connect the linear faces of ``blocks`` (tick order) and the sampled ``plant`` by name.

    Rules: a block input takes the latest signal of that name produced before it (the
    plant's outputs count as produced first); a block output that reuses an existing name
    redefines the signal for the blocks after it; ``X_prev`` is ``X`` delayed one tick; the
    plant's inputs take the final signals.  A name that no block produces is an external
    input.  ``inputs``/``outputs`` select the external inputs and the (final) signals to
    expose, renamed to ``input_names``/``output_names`` if given.
    """
    dt = plant.dt
    label = {s: s for s in plant.output_labels}
    used = set(label)

    def fresh(s: str) -> str:
        i = 1
        while f"{s}~{i}" in used:
            i += 1
        return f"{s}~{i}"

    systems, prevs = [], []
    for blk in blocks:
        sys = blk.linear(axis)
        ins = []
        for s in sys.input_labels:
            if s.endswith("_prev"):
                prevs.append(s)
                ins.append(s)
            else:
                ins.append(label.get(s, s))
                used.add(label.get(s, s))  # an external input keeps its name
        outs = []
        for s in sys.output_labels:
            lab = fresh(s) if s in used else s
            used.add(lab)
            label[s] = lab
            outs.append(lab)
        systems.append(_relabel(sys, ins, outs, blk.name))
    plant_in = [label.get(s, s) for s in plant.input_labels]
    systems.insert(0, _relabel(plant, plant_in, list(plant.output_labels), "plant"))
    for p in dict.fromkeys(prevs):
        src = label[p[: -len("_prev")]]
        systems.append(control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], dt, inputs=[src], outputs=[p], name=f"delay_{p}"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return control.interconnect(
            systems,
            inplist=list(inputs),
            outlist=[label[s] for s in outputs],
            inputs=list(input_names or inputs),
            outputs=list(output_names or outputs),
            check_unused=False,
            dt=dt,
        )
