"""The compiled tick kernel, generated from the blocks of the loop.

Mechanism (chosen for issue 8; see ``docs/architecture.md``): every block with a compiled
face (``controllers.blocks.base.KernelFace``) supplies a numba step function and named
parameter and state slots.  :func:`layout` lays the slots out (parameter rows ``P[axis,
slot]``, state columns ``S[run, axis, slot]``, record columns ``rec[tick, run, col]``)
by name, and :func:`generate` writes the tick kernel of the composition as Python source
that calls the step functions in tick order; the source goes to a file named by its hash
(``_generated/`` beside this module, or the user cache) and is imported, so numba caches
the compiled kernel on disk like any other.  A block without a compiled face (a
pure-Python denoiser) splits the tick into two compiled segments, ``sense`` (up to it)
and ``actuate`` (after it), and is stepped from Python between them, once per tick for the
whole batch.

The tick order, stated once (``docs/conventions.md`` §6), for every run ``r`` of the
batch at tick ``k``:

1. a run that has ended gets zero motor commands and nothing else;
2. sense: the blocks that read the gyro sensor (the gyro path) for every axis; a
   non-finite sample ends the run (status ``k``, zero motor commands);
3. the other blocks in order for each axis (denoiser, optional blocks, PI, amplifier);
   ``drive`` is written to the motor's ``ctrl``, held until the next tick (ZOH); the
   recorded signals go to ``rec[kc, r]``; ``X_prev`` slots take this tick's ``X``;
4. the base servos get their commands, the payload quaternion (and, for a full record,
   the whole sensor row) is recorded; a run whose true rate exceeds the limit or whose
   feedback is not finite ends (status ``k``, zero motor commands);

then the physics advances ``n_sub`` steps (``sim.core.batch_loop``).  Without a Python block
the generated ``run`` loops over the ticks ``k0 .. k1 - 1`` itself (the 32 ticks of one check
of MuJoCo's warnings, rows ``k - c0`` of the chunk's buffers), calling the tick and then MuJoCo's
``mjb_step`` through its C pointer (``sim.core.cbatch``): no Python between ticks.  It runs
without the GIL, as ``mujoco.batch`` steps: MuJoCo's batch threads may call a Python
warning handler (``sim.core.quiet``), which needs the GIL free.

Frame signals (provided by the kernel, not by blocks): ``gyro_x/y/z`` (the delayed gyro
sensor components), ``w_true`` (the true payload rate on the axis), ``n_gyro``
(``gerr[kc, r, a]``), ``r`` (``cmd[kc, a]``).

The kernel runs on chunks of ticks (``sim.core.runner``): ``k`` is the tick (what
``status`` records), ``kc`` its row in the chunk's buffers ``gerr``, ``cmd``, ``base`` and
``rec``.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import os
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types as nbt
from numba.extending import intrinsic

from controllers.blocks.base import Block
from sim.core.trace import RECORDED

__all__ = ["Layout", "layout", "compiled", "kernels", "IV_GYRO", "IV_QUAT", "IV_NBASE", "IV_TRUE", "IV_MOTOR"]

# the index vector iv: offsets in sensordata and actuator ids, named
IV_GYRO, IV_QUAT, IV_TRUE, IV_NBASE, IV_MOTOR = range(5)  # motors at IV_MOTOR + a, servos after
# RECORDED: the recorded signals (two columns each, one per axis), in record order (sim.core.trace)
FRAME_SIGNALS = ("gyro_x", "gyro_y", "gyro_z", "w_true", "n_gyro", "r")
FRAME_PARAMS = ("rate_limit",)


@intrinsic
def call_step(typingctx, fn, batch, ids, nid, nstep, stage):
    """``int mjb_step(mjBatch*, const int* ids, int nid, int nstep, int stage)`` called through
    its address ``fn`` (``sim.core.cbatch``), every argument an integer (``ids`` 0: NULL).

    An address, not a ctypes function: numba unboxes a ctypes function argument with a
    ``ctypes.cast`` per call (~2-10 us), once per chunk of ticks.
    """
    if not all(isinstance(a, nbt.Integer) for a in (fn, batch, ids, nid, nstep, stage)):
        return None
    sig = nbt.int32(fn, batch, ids, nid, nstep, stage)

    def codegen(context, builder, signature, args):
        p8, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
        fnty = ir.FunctionType(i32, [p8, p8, i32, i32, i32])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        ptrs = [builder.inttoptr(a, p8) for a in args[1:3]]
        ints = [builder.trunc(a, i32) for a in args[3:]]
        return builder.call(f, [*ptrs, *ints])

    return sig, codegen


def compiled(fn, *example_args):
    """The compiled entry point of a kernel for these argument types.

    Calling a numba dispatcher re-derives the type of every argument at every call
    (~0.6 us for a dozen arrays); the entry point of the matching overload does only the
    unboxing.  Compiles (or loads from the cache) on first use.
    """
    sig = tuple(nb.typeof(a) for a in example_args)
    if sig not in fn.overloads:
        fn.compile(sig)
    return fn.overloads[sig].entry_point


@dataclass(frozen=True)
class Layout:
    """Where every named slot is: parameter rows, state columns, signal buffers, records."""

    blocks: tuple[Block, ...]
    param: dict[str, int]  # "block.slot" -> row in P
    state: dict[str, int]  # "block.slot" -> column in S
    signal: dict[str, int]  # signal -> column in the signal buffer
    record: dict[str, int]  # recorded signal -> first column (two axes) in rec
    n_param: int
    n_state: int
    python_block: int | None  # index in blocks of the block stepped from Python
    prev: dict[str, int] = field(default_factory=dict)  # "X_prev" -> state column
    quat_col: int = 8
    n_rec_base: int = 12

    def params(self, rate_limit: float, n_axes: int = 2) -> np.ndarray:
        """The parameter rows ``(n_axes, n_param)`` from the blocks' values."""
        p = np.zeros((n_axes, self.n_param))
        p[:, self.param["frame.rate_limit"]] = rate_limit
        for b in self.blocks:
            if b.kernel is None:
                continue
            for i, name in enumerate(b.kernel.params):
                p[:, self.param[f"{b.name}.{name}"]] = b.kernel.values[:, i]
        return p

    def arrays(self) -> list[np.ndarray]:
        """The blocks' extra arrays, in kernel-argument order."""
        return [np.ascontiguousarray(arr, dtype=float) for b in self.blocks if b.kernel for _, arr in b.kernel.arrays]


def _kernel_inputs(b: Block) -> tuple[str, ...]:
    return b.kernel.inputs if b.kernel is not None and b.kernel.inputs is not None else b.inputs


#: Signals a composition must produce (the motor command and the recorded ones).
REQUIRED = ("g", "yf", "drive")


def _check_signals(blocks: tuple[Block, ...]) -> None:
    """Refuse, by name, what the generated kernel could not wire: two blocks of one name
    (their slots would share keys), an input that neither the frame nor an earlier block
    provides, an ``X_prev`` of an ``X`` that nothing produces, a missing required signal."""
    names = [b.name for b in blocks]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"block names must be unique in a loop, repeated: {dup}")
    produced = set(FRAME_SIGNALS)
    every = produced | {s for b in blocks for s in b.outputs}
    for b in blocks:
        for s in dict.fromkeys(_kernel_inputs(b) + b.inputs):
            if s.endswith("_prev"):
                if s[: -len("_prev")] not in every:
                    raise ValueError(
                        f"block '{b.name}': input '{s}' is the previous tick of '{s[:-5]}', which no block produces"
                    )
            elif s not in produced and b.kernel is not None and s in _kernel_inputs(b):
                hint = "a later block produces it" if s in every else f"known here: {sorted(produced)}"
                raise ValueError(f"block '{b.name}': input '{s}' is not produced before it ({hint})")
        produced.update(b.outputs)
    missing = [s for s in REQUIRED if s not in produced]
    if missing:
        raise ValueError(f"the loop's blocks produce no {missing} (needed by the kernel)")


def layout(blocks: tuple[Block, ...]) -> Layout:
    """Lay out the named slots of a composition (frame slots first, then each block's)."""
    param = {f"frame.{n}": i for i, n in enumerate(FRAME_PARAMS)}
    state: dict[str, int] = {}
    signal: dict[str, int] = {s: i for i, s in enumerate(FRAME_SIGNALS)}
    py = [i for i, b in enumerate(blocks) if b.kernel is None]
    if len(py) > 1:
        raise ValueError(f"at most one block without a compiled face per loop, got {[blocks[i].name for i in py]}")
    _check_signals(blocks)
    prev: dict[str, int] = {"drive_prev": -1}  # the frame keeps the last drive (drive-aware denoisers)
    for b in blocks:
        for s in _kernel_inputs(b) + b.inputs:
            if s.endswith("_prev") and s not in prev:
                prev[s] = -1
        for s in b.outputs:
            signal.setdefault(s, len(signal))
        if b.kernel is None:
            continue
        for n in b.kernel.params:
            param[f"{b.name}.{n}"] = len(param)
        for n in b.kernel.states:
            state[f"{b.name}.{n}"] = len(state)
    for s in prev:
        prev[s] = len(state)
        state[f"prev.{s}"] = prev[s]
    record, col = {}, 0
    for s in RECORDED:
        record[s] = col
        col += 2
    return Layout(
        tuple(blocks),
        param,
        state,
        signal,
        record,
        len(param),
        len(state),
        py[0] if py else None,
        prev,
        quat_col=col,
        n_rec_base=col + 4,
    )


# ------------------------------------------------------------------------ generation
def _frame_expr(s: str, lay: Layout) -> str:
    if s in lay.prev:
        return f"S[r, a, {lay.prev[s]}]"
    return {
        "gyro_x": "sens[r, iv[IV_GYRO]]",
        "gyro_y": "sens[r, iv[IV_GYRO] + 1]",
        "gyro_z": "sens[r, iv[IV_GYRO] + 2]",
        "w_true": "sens[r, iv[IV_TRUE] + 2 - a]",
        "n_gyro": "gerr[kc, r, a]",
        "r": "cmd[kc, a]",
    }.get(s, f"sig[r, a, {lay.signal[s]}]")


def _call(i: int, b: Block, lay: Layout, cur: dict[str, str], arr_names: list[str], store: bool = True) -> list[str]:
    """One block's call; ``store`` also writes its outputs to the signal buffer (needed when a
    later loop over the axes, or the Python-stepped block, reads them; the last segment's
    signals stay in locals)."""
    kf = b.kernel
    p0 = min((lay.param[f"{b.name}.{n}"] for n in kf.params), default=0)
    s0 = min((lay.state[f"{b.name}.{n}"] for n in kf.states), default=0)
    ins = ", ".join(cur.get(s, _frame_expr(s, lay)) for s in _kernel_inputs(b))
    arrs = "".join(f"{n}, " for n in arr_names)
    outs = [f"v{i}_{o}" for o in b.outputs]
    lhs = ", ".join(outs + (["ok"] if kf.checks_finite else []))
    lines = [f"{lhs} = _b{i}(P, S, r, a, {p0}, {s0}, {arrs}{ins})"]
    for o, v in zip(b.outputs, outs, strict=True):
        cur[o] = v
        if store:
            lines.append(f"sig[r, a, {lay.signal[o]}] = {v}")
    return lines


def generate(lay: Layout) -> str:
    """The Python source of the kernels of a composition (see the module docstring)."""
    blocks = lay.blocks
    imports, arr_args, arr_of = [], [], {}
    for i, b in enumerate(blocks):
        if b.kernel is None:
            continue
        imports.append(f"from {b.kernel.module} import {b.kernel.function} as _b{i}")
        arr_of[i] = [f"A{i}_{n}" for n, _ in b.kernel.arrays]
        arr_args += arr_of[i]
    arr_sig = "".join(f", {a}" for a in arr_args)
    sense = [i for i, b in enumerate(blocks) if b.kernel is not None and b.kernel.checks_finite]
    split = lay.python_block
    pre = [i for i in range(len(blocks)) if i not in sense and (split is None or i < split)]
    post = [i for i in range(len(blocks)) if split is not None and i > split]

    def axis_body(idx: list[int], cur: dict[str, str], indent: str, finish: bool) -> list[str]:
        out = []
        for i in idx:
            out += [indent + ln for ln in _call(i, blocks[i], lay, cur, arr_of[i], store=not finish)]
        if finish:
            drive = cur.get("drive", f"sig[r, a, {lay.signal['drive']}]")
            out.append(f"{indent}ctrl[r, iv[IV_MOTOR + a]] = {drive}")
            for s, c in lay.prev.items():
                out.append(f"{indent}S[r, a, {c}] = {cur.get(s[:-5], _frame_expr(s[:-5], lay))}")
            wt = _frame_expr("w_true", lay)
            out.append(f"{indent}wt = {wt}")
            for s, c in lay.record.items():
                v = "wt" if s == "w_true" else cur.get(s, _frame_expr(s, lay))
                out.append(f"{indent}rec[kc, r, {c} + a] = {v}")
            yf = cur.get("yf", _frame_expr("yf", lay))
            out.append(f"{indent}if not (math.isfinite(wt) and math.isfinite({yf})) or abs(wt) > P[a, 0]:")
            out.append(f"{indent}    bad = True")
        return out

    def sense_part(indent: str) -> list[str]:
        out = [f"{indent}good = True", f"{indent}for a in range(2):"]
        cur: dict[str, str] = {}
        for i in sense:
            out += [indent + "    " + ln for ln in _call(i, blocks[i], lay, cur, arr_of[i])]
            out.append(f"{indent}    if not ok:")
            out.append(f"{indent}        good = False")
        out += [
            f"{indent}if not good:",
            f"{indent}    status[r] = k",
            f"{indent}    for a in range(2):",
            f"{indent}        ctrl[r, iv[IV_MOTOR + a]] = 0.0",
            f"{indent}    continue",
        ]
        return out

    def finish_run(indent: str) -> list[str]:
        return [
            f"{indent}for j in range(4):",
            f"{indent}    rec[kc, r, {lay.quat_col} + j] = sens[r, iv[IV_QUAT] + j]",
            f"{indent}for j in range(iv[IV_NBASE]):",
            f"{indent}    ctrl[r, iv[IV_MOTOR + 2 + j]] = base[kc, r, j]",
            f"{indent}for j in range(rec.shape[2] - {lay.n_rec_base}):",
            f"{indent}    rec[kc, r, {lay.n_rec_base} + j] = sens[r, j]",
            f"{indent}if bad:",
            f"{indent}    status[r] = k",
            f"{indent}    for a in range(2):",
            f"{indent}        ctrl[r, iv[IV_MOTOR + a]] = 0.0",
        ]

    dead = [
        "        if status[r] >= 0:",
        "            for a in range(2):",
        "                ctrl[r, iv[IV_MOTOR + a]] = 0.0",
        "            continue",
    ]
    head = "(k, kc, sens, ctrl, P, S, gerr, cmd, base, iv, sig, rec, status" + arr_sig + "):"
    src = [
        '"""Generated by sim.core.kernel from the blocks: ' + ", ".join(b.name for b in blocks) + '."""',
        "import math",
        "import numba as nb",
        "from sim.core.kernel import call_step",
        f"IV_GYRO, IV_QUAT, IV_TRUE, IV_NBASE, IV_MOTOR = {IV_GYRO}, {IV_QUAT}, {IV_TRUE}, {IV_NBASE}, {IV_MOTOR}",
        *imports,
        "",
        "",
    ]
    if split is None:
        src += ["@nb.njit(cache=True)", "def tick" + head, "    for r in range(sens.shape[0]):", *dead]
        src += sense_part("        ")
        src += ["        bad = False", "        for a in range(2):"]
        src += axis_body(pre, {}, "            ", True)
        src += finish_run("        ")
        args = "sens, ctrl, P, S, gerr, cmd, base, iv, sig, rec, status" + arr_sig
        src += [
            "",
            "",
            "@nb.njit(cache=True, nogil=True)",
            f"def run(k0, k1, c0, step_fn, bptr, ids, nid, nsub, stage, {args}):",
            "    k = k0",
            "    while k < k1:",
            f"        tick(k, k - c0, {args})",
            "        if call_step(step_fn, bptr, ids, nid, nsub, stage) != 0:",
            "            return k, True",
            "        k += 1",
            "    return k, False",
        ]
    else:
        src += ["@nb.njit(cache=True)", "def sense" + head, "    for r in range(sens.shape[0]):"]
        src += ["        if status[r] >= 0:", "            continue"]
        src += sense_part("        ")
        if pre:
            src += ["        for a in range(2):"] + axis_body(pre, {}, "            ", False)
        src += ["", "", "@nb.njit(cache=True)", "def actuate" + head, "    for r in range(sens.shape[0]):", *dead]
        src += ["        bad = False", "        for a in range(2):"]
        src += axis_body(post, {}, "            ", True)
        src += finish_run("        ")
    return "\n".join(src) + "\n"


def _cache_dirs() -> list[Path]:
    """Where the generated source may go, in order of preference."""
    env = [Path(os.environ["LOSIM_KERNEL_DIR"])] if os.environ.get("LOSIM_KERNEL_DIR") else []
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "losim" / "kernels"
    return [*env, Path(__file__).resolve().parent / "_generated", user]


def _write_source(src: str, filename: str) -> Path:
    """The path of a file holding exactly ``src``, written if absent or stale.

    A file that does not hold ``src`` (truncated by a kill mid-write, corrupt, not text) is
    replaced atomically (a private temporary file, then ``os.replace``), so two processes
    writing at once both leave the same text.  A directory that cannot be created or
    written (read-only package) is skipped for the next one of :func:`_cache_dirs`.
    """
    errors = []
    for d in _cache_dirs():
        path = d / filename
        try:
            if path.read_text(encoding="utf-8") == src:
                return path
        except (OSError, UnicodeDecodeError):
            pass
        tmp = None
        try:
            d.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{filename}.", suffix=".tmp", dir=d)
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(src)
            os.chmod(tmp, 0o644)  # mkstemp makes it private; the cache may be shared
            os.replace(tmp, path)
            return path
        except OSError as exc:
            errors.append(f"{d}: {exc}")
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
    raise OSError("no writable directory for the generated kernel: " + "; ".join(errors))


_LOADED: dict[str, object] = {}


def kernels(lay: Layout):
    """The generated module of a layout (``tick`` and ``run``, or ``sense`` and ``actuate``)."""
    src = generate(lay)
    h = hashlib.sha256(src.encode()).hexdigest()[:16]
    if h in _LOADED:
        return _LOADED[h]
    path = _write_source(src, f"losim_kernel_{h}.py")
    name = f"losim_kernel_{h}"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    _LOADED[h] = mod
    return mod
