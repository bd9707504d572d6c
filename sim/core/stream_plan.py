"""How a batch is cut for streaming (``sim.core.runner``): seeds in groups, ticks in chunks.

Light on purpose (the schema's scenario only, no MuJoCo or numba): the memory estimate
(``sim.core.limits.estimate_run_bytes``) plans the same groups and chunks as the runner
before a scenario is resolved, so a refusal costs no second of imports.
"""

from __future__ import annotations

from sim.core.trace import N_REC_BASE

__all__ = ["CHECK_TICKS", "GROUP_MAX", "GROUP_BYTES", "CHUNK_BYTES", "CHUNK_MIN", "CHUNK_MAX", "plan"]

#: Ticks between the checks of MuJoCo's warnings (their tick is known to within it).
CHECK_TICKS = 32
#: Seeds per group (one MuJoCo batch) at most: enough to amortise the per-chunk Python work.
GROUP_MAX = 64
#: What a group's length-proportional arrays (random base-motion records) may take, bytes.
GROUP_BYTES = 256 * 2**20
#: What a chunk's buffers and the metrics' work arrays on them may take, bytes.
CHUNK_BYTES = 16 * 2**20
#: Ticks per chunk, at least and at most (a multiple of :data:`CHECK_TICKS`).
CHUNK_MIN, CHUNK_MAX = 256, 16384
#: Bytes per run per tick of a chunk: the buffers (record, gyro error, base motion) and
#: the work arrays of the LOS error and the metrics (~48 float64 per run-tick, measured).
_CHUNK_RUN_TICK = 8 * 48


def plan(built, n_runs: int, full_record: bool) -> tuple[int, int]:
    """``(group, chunk)``: seeds per group and ticks per chunk of a batch of ``n_runs`` runs of
    ``built`` (a resolved scenario, or anything with its ``scenario``).

    A group holds :data:`GROUP_MAX` seeds at most, and fewer when its random base-motion
    records (8 bytes per tick per component per seed) would pass :data:`GROUP_BYTES`; a
    chunk is :data:`CHUNK_BYTES` of buffers for the group (between :data:`CHUNK_MIN` and
    :data:`CHUNK_MAX` ticks, never more than the run).
    """
    from sim.core.resolve import N_SENSOR  # (light: the sensor layout; resolve imports limits)

    scn = built.scenario
    d = scn.disturbance
    n_random = len(d.base_rate.random) + len(d.linear_vibration.random)
    per_seed = 8 * scn.n_ticks * n_random
    group = max(1, min(GROUP_MAX, n_runs, GROUP_BYTES // per_seed if per_seed else GROUP_MAX))
    cols = N_REC_BASE + (N_SENSOR if full_record else 0)  # the record's columns (Layout.n_rec_base)
    per_tick = group * (_CHUNK_RUN_TICK + 8 * cols)
    chunk = max(CHUNK_MIN, min(CHUNK_MAX, CHUNK_BYTES // per_tick))
    chunk -= chunk % CHECK_TICKS
    return group, max(CHECK_TICKS, min(chunk, -(-scn.n_ticks // CHECK_TICKS) * CHECK_TICKS))
