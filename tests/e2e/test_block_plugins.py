"""An optional loop block from its own package, found through the entry points ``losim.blocks``
(the same mechanism as the denoisers'): a command gain ``r -> k r``, written into tmp_path with a
hand-written ``.dist-info`` on a subprocess's ``PYTHONPATH`` (nothing installed in the venv).

Checked: ``losim run`` with the block switched on gives the linear model's command channel
scaled by ``k`` (the block's linear face is in the one interconnect), the compiled face runs
in the kernel (the run finishes with the same stabilisation metrics as without it, the
command being zero), and a broken block plug-in is one line, exit 2.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tests.paths import ROOT

pytestmark = pytest.mark.slow

_SCRIPT = Path(sys.executable).with_name("losim")
LOSIM = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-c", "from sim.cli import app; app()"]

BLOCK = textwrap.dedent(
    '''
    """A command gain r -> k r: one module, no losim file edited."""
    import control
    import numba as nb
    import numpy as np
    from pydantic import BaseModel, ConfigDict

    from controllers.blocks.base import Block, KernelFace


    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        k: float


    @nb.njit(cache=True, inline="always")
    def step(P, S, r, a, p0, s0, rr):
        return P[a, p0] * rr


    class CommandGain:
        name = "cmdgain"
        Params = Params
        after = "command"
        description = "r -> k r"

        @classmethod
        def build(cls, params, scenario):
            dt = 1.0 / scenario.control_hz
            face = control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[params.k]], dt,
                              inputs=["r"], outputs=["r"], name="cmdgain")
            return Block("cmdgain", ("r",), ("r",), (face, face),
                         KernelFace(module=__name__, function="step", params=("k",),
                                    values=np.full((2, 1), params.k)))
    '''
)


def _dist(where: Path, name: str, eps: dict[str, str]) -> None:
    di = where / f"{name}-0.1.dist-info"
    di.mkdir(parents=True)
    (di / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (di / "entry_points.txt").write_text("[losim.blocks]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()))


@pytest.fixture(scope="module")
def env(tmp_path_factory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("blockplug")
    (root / "good" / "cmdgainpkg").mkdir(parents=True)
    (root / "good" / "cmdgainpkg" / "__init__.py").write_text("")
    (root / "good" / "cmdgainpkg" / "gain.py").write_text(BLOCK)
    _dist(root / "good", "cmdgainpkg", {"cmdgain": "cmdgainpkg.gain:CommandGain"})
    _dist(root / "broken", "brokenblocks", {"nothere": "brokenblocks.missing:Thing"})
    old = os.environ.get("PYTHONPATH", "")
    path = [str(root / "good"), str(root / "broken"), str(ROOT)] + ([old] if old else [])
    e = dict(os.environ, PYTHONPATH=os.pathsep.join(path), COLUMNS="200", LOSIM_KERNEL_DIR=str(root / "kernels"))
    e.update(XDG_CONFIG_HOME=str(root / "cfg"), XDG_DATA_HOME=str(root / "data"))
    return e


def _losim(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([*LOSIM, *args], env=env, cwd=ROOT, capture_output=True, text=True, timeout=600)


def _py(code: str, env: dict[str, str]) -> str:
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_block_plugin_enters_the_linear_model_and_the_kernel(env, tmp_path) -> None:
    code = textwrap.dedent(
        """
        import control, numpy as np
        from sim.core.resolve import resolve
        from sim.core.scenario import load_scenario
        p = "scenarios/paper_rate_noise.yaml"
        a = resolve(load_scenario(p, ["blocks={cmdgain: {k: 2.5}}"]), p)
        b = resolve(load_scenario(p), p)
        z = np.exp(2j * np.pi * 7.0 / 1000)
        ha = complex(control.ss2tf(a.loops["elevation"].closed_loop()["command"])(z))
        hb = complex(control.ss2tf(b.loops["elevation"].closed_loop()["command"])(z))
        print([blk.name for blk in a.blocks], abs(ha / hb))
        """
    )
    out = _py(code, env)
    assert "'cmdgain'" in out
    assert abs(float(out.split()[-1]) - 2.5) < 1e-9
    args = ["scenarios/quickstart.yaml", "--set", "duration_s=3", "--set", "output.recording=false"]
    with_block = _losim(["run", *args, "--set", "blocks={cmdgain: {k: 2}}", "--out", str(tmp_path / "a")], env)
    assert with_block.returncode == 0, with_block.stderr
    plain = _losim(["run", *args, "--out", str(tmp_path / "b")], env)
    assert plain.returncode == 0, plain.stderr
    ma = json.loads((tmp_path / "a" / "metrics.json").read_text())["axes"]
    mb = json.loads((tmp_path / "b" / "metrics.json").read_text())["axes"]
    for axis in ("azimuth", "elevation"):  # zero command: a command gain changes nothing
        assert ma[axis]["jitter_rms_urad"] == mb[axis]["jitter_rms_urad"]


def test_broken_block_plugin_is_one_line(env) -> None:
    out = _losim(["validate", "scenarios/quickstart.yaml", "--set", "blocks={nothere: {}}"], env)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "blocks.nothere" in lines[0] and "brokenblocks.missing:Thing" in lines[0], out.stderr
