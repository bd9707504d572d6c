"""A denoiser from its own package, found through the entry points ``losim.denoisers``, in ``losim compare``.

The package is the example of ``docs/plugins.md``, written from that page's code blocks into
``tmp_path``, with a hand-written ``mypkg-0.1.dist-info/`` (``METADATA``, and an
``entry_points.txt`` made from the example's ``[project.entry-points."losim.denoisers"]``).
Nothing is installed into the shared venv, because other tests run in parallel. Instead the
folder goes on the ``PYTHONPATH`` of a ``losim`` subprocess. Next to it sits a broken plug-in,
whose module does not exist. It must not disturb the others, and naming it must give one
line that names its entry point.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "plugins.md"
QUICKSTART = ROOT / "scenarios" / "quickstart.yaml"
_SCRIPT = Path(sys.executable).with_name("losim")
LOSIM = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-c", "from sim.cli import app; app()"]


def doc_files() -> dict[str, str]:
    """``{path: text}`` of the code blocks of docs/plugins.md headed by a bold file name."""
    return dict(re.findall(r"^\*\*`([^`]+)`\*\*\n\n```\w*\n(.*?)^```", DOC.read_text(), re.S | re.M))


def _dist_info(where: Path, name: str, version: str, eps: dict[str, str]) -> str:
    """Write ``NAME-VERSION.dist-info`` (what ``pip install`` would) into ``where``; return
    its entry_points.txt."""
    di = where / f"{name}-{version}.dist-info"
    di.mkdir(parents=True)
    (di / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    text = "[losim.denoisers]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items())
    (di / "entry_points.txt").write_text(text)
    return text


@pytest.fixture(scope="module")
def plugins(tmp_path_factory) -> Path:
    """The example package (and the broken one) as folders to put on ``sys.path``."""
    root = tmp_path_factory.mktemp("plugins")
    files = doc_files()
    assert set(files) == {"pyproject.toml", "mypkg/ema.py", "mypkg/slew.py"}
    proj = root / "mypkg"
    (proj / "mypkg").mkdir(parents=True)
    (proj / "mypkg" / "__init__.py").write_text("")
    for rel, text in files.items():
        (proj / rel).write_text(text)
    meta = tomllib.loads(files["pyproject.toml"])["project"]
    eps = meta["entry-points"]["losim.denoisers"]
    assert eps == {"ema": "mypkg.ema:EMADenoiser", "slew": "mypkg.slew:SlewDenoiser"}
    text = _dist_info(proj, meta["name"], meta["version"], eps)
    assert f"```\n{text}```" in DOC.read_text()  # the page shows the entry_points.txt pip writes
    broken = root / "broken"
    _dist_info(broken, "brokenpkg", "0.1", {"broken": "brokenpkg.missing:Thing"})
    return root


def _env(plugins: Path) -> dict[str, str]:
    old = os.environ.get("PYTHONPATH", "")
    path = [str(plugins / "mypkg"), str(plugins / "broken"), str(ROOT)] + ([old] if old else [])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path), COLUMNS="200")
    env.update(XDG_CONFIG_HOME=str(plugins / "home" / "config"), XDG_DATA_HOME=str(plugins / "home" / "data"))
    return env


def _losim(args: list[str], plugins: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        LOSIM + args, cwd=ROOT, env=_env(plugins), capture_output=True, text=True, timeout=600, check=False
    )


def test_the_plugins_run_in_losim_compare(plugins: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    specs = ["none", "ema", "ema:cutoff_hz=40", "slew"]
    args = ["compare", str(QUICKSTART), "--denoisers", ",".join(specs), "--seeds", "2"]
    r = _losim(args + ["--set", "duration_s=3", "--set", "output.recording=false", "--out", str(out)], plugins)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["configs"]) == specs and summary["reference"] == "none"
    rows = list(csv.DictReader(open(out / "compare.csv")))
    assert {(r["config"], r["seed"], r["axis"]) for r in rows} == {
        (d, str(s), a) for d in specs for s in summary["seeds"] for a in ("azimuth", "elevation")
    }
    assert all(r["status"] == "ok" for r in rows)
    jit = {d: [float(r["jitter_rms_urad"]) for r in rows if r["config"] == d] for d in specs}
    assert all(math.isfinite(v) and v > 0 for vals in jit.values() for v in vals)
    assert jit["ema"] != jit["none"] and jit["ema:cutoff_hz=40"] != jit["ema"]  # in the loop, with its parameter
    el = {d: summary["configs"][d]["axes"]["elevation"] for d in specs}
    # ema is an LTIDenoiser: in the linear model, its latency the EMA's a / (1 - a) samples
    assert el["ema"]["loop"]["source"] == "linear model"
    a = math.exp(-2 * math.pi * 100.0 / 1000.0)
    assert el["ema"]["loop"]["latency_s"] == pytest.approx(a / (1 - a) / 1000.0, rel=1e-3)
    assert el["ema:cutoff_hz=40"]["loop"]["phase_margin_deg"] < el["ema"]["loop"]["phase_margin_deg"]
    # slew is pure Python (no transfer function): identified in the simulator
    assert el["slew"]["loop"]["source"] == "identified by sine sweeps in the simulator"
    assert math.isfinite(el["slew"]["jitter_rms_urad"]["diff_to_ref"])


def test_a_plugin_in_a_scenario_and_a_broken_one(plugins: Path, tmp_path: Path) -> None:
    r = _losim(
        ["validate", str(QUICKSTART), "--set", "denoiser.name=ema", "--set", "denoiser.params.cutoff_hz=200"], plugins
    )
    assert r.returncode == 0, r.stderr
    r = _losim(
        ["validate", str(QUICKSTART), "--set", "denoiser.name=ema", "--set", "denoiser.params.cutoff=80"], plugins
    )
    assert r.returncode == 2 and "denoiser.params.cutoff: Extra inputs are not permitted" in r.stderr
    out = tmp_path / "out"
    r = _losim(["compare", str(QUICKSTART), "--denoisers", "none,broken", "--seeds", "2", "--out", str(out)], plugins)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert r.stderr == (
        f"losim: {QUICKSTART}: --denoisers: plug-in denoiser 'broken' (entry point 'broken = brokenpkg.missing:Thing' "
        "(group losim.denoisers, from brokenpkg 0.1)): cannot be loaded: ModuleNotFoundError: No module named "
        "'brokenpkg'\n"
    )
    assert not out.exists()


def test_the_example_classes_conform_in_process(plugins: Path, monkeypatch) -> None:
    """Cheap checks of both examples in this process: the protocol, DC gain, process = step loop."""
    import importlib.metadata

    from filters.plugins import Registry
    from filters.registry import GROUP, DenoiserConfig, plugin_problems
    from filters.registry import make_denoiser as make

    monkeypatch.syspath_prepend(str(plugins / "mypkg"))
    dist = next(importlib.metadata.distributions(path=[str(plugins / "mypkg")]))
    reg = Registry(GROUP, "denoiser", check=plugin_problems, find=lambda: dist.entry_points)
    monkeypatch.setattr("filters.registry.REGISTRY", reg)
    try:
        assert reg.known() == ["ema", "slew"] and reg.problems() == []
        xs = np.random.default_rng(0).standard_normal((500, 3, 2)) * 0.01
        for name in reg.known():
            den = make(DenoiserConfig(name=name), 1000.0)
            ys = den.process(xs)
            den.reset(3, 2)
            np.testing.assert_array_equal(ys, np.array([den.step(x) for x in xs]))
            c = np.full((3000, 1, 2), 0.01)
            assert den.process(c)[-1] == pytest.approx(den.dc_gain() * c[-1])
            assert den.describe()["name"] == name
    finally:
        for mod in [m for m in sys.modules if m == "mypkg" or m.startswith("mypkg.")]:
            del sys.modules[mod]
