"""The Denoiser protocol, the registry with its entry-point plug-ins, and the spec parser.

Every registered class (and each form ``kalman-ar2`` builds) has every member of
:class:`filters.base.Denoiser` with a matching signature; a broken plug-in gives one
message naming its entry point and what is wrong.  The plug-ins here are
``importlib.metadata.EntryPoint`` objects handed to a fresh :class:`filters.plugins.Registry`
(nothing installed); ``tests/e2e/test_plugins.py`` runs a real one through ``losim compare``.
"""

from __future__ import annotations

import importlib.metadata
import inspect
import sys
from typing import Any, ClassVar

import numpy as np
import pytest

from filters.base import Denoiser, LTIDenoiser
from filters.conformance import _contract, instance_problems, protocol_problems
from filters.kalman_ar2 import KalmanAR2Steady, KalmanAR2TimeVarying
from filters.plugins import PluginError, Registry, UnknownNameError
from filters.registry import GROUP, REGISTRY, DenoiserConfig, DenoiserSpecError, make_denoiser, plugin_problems
from filters.simple import LowpassDenoiser, NoneParams
from filters.spec import SpecError, parse_denoiser_spec, spec_overrides, split_denoiser_specs
from tests.unit.filters.test_filters_misc import CASES, FS, make, registry_name

# ------------------------------------------------------------------------ the protocol


@pytest.mark.parametrize("name", sorted(REGISTRY.builtins))
def test_every_registered_class_has_every_member_with_its_signature(name: str) -> None:
    cls = REGISTRY.builtins[name]
    assert protocol_problems(cls) == []
    contract = _contract(Denoiser)
    for member in [*contract["class"], *contract["property"], *contract["method"]]:
        assert hasattr(cls, member), member
    for member, sig in contract["method"].items():
        if member == "__init__":
            continue
        got = inspect.signature(getattr(cls, member))
        want = [(p.name, p.default) for p in sig.parameters.values()]
        assert [(p.name, p.default) for p in got.parameters.values()][: len(want)] == want, member


@pytest.mark.parametrize("cls", [KalmanAR2Steady, KalmanAR2TimeVarying])
def test_both_forms_of_kalman_ar2_conform(cls: type) -> None:
    assert protocol_problems(cls) == []


@pytest.mark.parametrize("case", list(CASES))
def test_every_built_denoiser_has_the_instance_members(case: str) -> None:
    den = make(case)
    assert instance_problems(den) == []
    assert isinstance(den, Denoiser)
    assert isinstance(den.params, REGISTRY[registry_name(case)].Params)
    assert den.sample_hz == FS and den.n_axes == 2


def test_the_contract_is_read_from_the_protocol_itself() -> None:
    c = _contract(Denoiser)
    assert set(c["class"]) == {"name", "Params", "needs_input", "offline"}
    assert set(c["instance"]) == {"params", "sample_hz", "n_axes"}
    assert set(c["property"]) == {"latency_s"}
    assert set(c["method"]) == {"__init__", "reset", "step", "process", "transfer_function", "dc_gain", "describe"}
    assert str(c["method"]["transfer_function"]).startswith("(self, axis: 'int' = 0)")


class _Good(LTIDenoiser):
    name: ClassVar[str] = "good"
    Params = NoneParams

    def __init__(self, params: NoneParams, sample_hz: float, n_axes: int = 2) -> None:
        super().__init__(sample_hz, n_axes)
        self.params = params


class _Drifted:
    """The mistakes the old protocol let through: no Params, transfer_function without axis."""

    name: ClassVar[str] = "drifted"
    needs_input: ClassVar[bool] = False
    offline = "no"

    def __init__(self, params: Any, sample_hz: float) -> None:
        pass

    latency_s = 0.0

    def reset(self, n_runs: int, n_axes: int) -> None:
        pass

    @staticmethod
    def step(x, u=None):
        return x

    def process(self, xs, us=None, engine: str = "numpy") -> np.ndarray:  # an extra, defaulted: fine
        return xs

    def transfer_function(self) -> None:
        return None

    def dc_gain(self, axis: int = 1) -> float:
        return 1.0

    @classmethod
    def params_from_gyro(cls, gyro):
        return None


def test_protocol_problems_names_each_mistake() -> None:
    assert protocol_problems(_Good) == []
    got = protocol_problems(_Drifted)
    assert got == [
        "missing class attribute Params",
        "offline must be a bool, not 'no'",
        "constructor (params, sample_hz) does not match the protocol's (params, sample_hz, n_axes=2)",
        "step must be a plain method step(self, x, u=None), not a staticmethod",
        "transfer_function(self) does not match the protocol's transfer_function(self, axis=0)",
        "dc_gain(self, axis=1) does not match the protocol's dc_gain(self, axis=0)",
        "missing method describe(self)",
        "params_from_gyro(cls, gyro) does not match the protocol's params_from_gyro(cls, gyro, sample_hz)",
    ]
    assert protocol_problems(len) == ["is a builtin_function_or_method, not a class"]


def test_an_instance_without_params_is_named() -> None:
    class NoParams(_Good):
        def __init__(self, params, sample_hz, n_axes=2):
            LTIDenoiser.__init__(self, sample_hz, n_axes)

    assert instance_problems(NoParams(NoneParams(), FS)) == ["no attribute params after __init__ (set self.params)"]


# ------------------------------------------------------------------------ the registry

#: Module attributes the entry points below point at (this module, importable as tests.unit.filters.test_registry).
HERE = __name__


class Mine(_Good):
    """A conforming plug-in."""

    name: ClassVar[str] = "mine"


class Misnamed(_Good):
    name: ClassVar[str] = "other"


NOT_A_CLASS = 3


def _ep(name: str, value: str) -> importlib.metadata.EntryPoint:
    return importlib.metadata.EntryPoint(name, value, GROUP)


def _registry(*eps: importlib.metadata.EntryPoint) -> Registry:
    reg = Registry(GROUP, "denoiser", check=plugin_problems, find=lambda: list(eps))
    for cls in REGISTRY.builtins.values():
        reg.register(cls)
    return reg


def test_a_plugin_is_found_lazily_and_listed() -> None:
    calls = []

    def find():
        calls.append(1)
        return [_ep("mine", f"{HERE}:Mine")]

    reg = Registry(GROUP, "denoiser", check=plugin_problems, find=find)
    reg.register(LowpassDenoiser)
    assert calls == []  # nothing read before the first lookup
    assert reg.known() == ["lowpass", "mine"] and "mine" in reg and calls == [1]
    assert reg["mine"] is Mine and reg["lowpass"] is LowpassDenoiser
    assert list(reg) == ["lowpass", "mine"] and len(reg) == 2 and calls == [1]
    assert dict(reg.builtins) == {"lowpass": LowpassDenoiser}
    with pytest.raises(UnknownNameError, match=r"^unknown denoiser 'nope'; known: lowpass, mine$"):
        reg["nope"]
    assert reg.get("nope") is None


def test_builtins_are_known_by_name_and_imported_on_lookup() -> None:
    """A built-in registered lazily is listed, checked with ``in`` and named in the unknown
    message without being imported; its first lookup imports it; ``builtins`` keeps the
    order of registration."""
    reg = Registry(GROUP, "denoiser", check=plugin_problems, find=lambda: [])
    reg.register(LowpassDenoiser)
    reg.register_lazy("mine", f"{HERE}:Mine")
    assert reg._lazy == {"mine": f"{HERE}:Mine"}
    assert "mine" in reg and reg.known() == ["lowpass", "mine"] and reg.origin("mine") == "built-in"
    with pytest.raises(UnknownNameError, match=r"known: lowpass, mine$"):
        reg["nope"]
    assert reg._lazy  # still not imported
    assert reg["mine"] is Mine and not reg._lazy
    assert list(reg.builtins) == ["lowpass", "mine"]
    clash = Registry(GROUP, "denoiser", find=lambda: [_ep("mine", f"{HERE}:Mine")])
    clash.register_lazy("mine", f"{HERE}:Mine")
    with pytest.raises(PluginError, match="clashes with the built-in"):
        clash["mine"]


def test_the_builtin_table_names_each_class_by_its_name() -> None:
    from filters.registry import BUILTINS

    assert list(REGISTRY.builtins) == list(BUILTINS)
    for name, cls in REGISTRY.builtins.items():
        assert cls.name == name, (name, cls)


def test_the_light_params_and_offline_set_are_the_classes_own() -> None:
    """Each built-in's ``Params`` is found without its class's module (the light refusal of a
    parameter, :func:`filters.registry.check_denoiser_params`) and is the class's own; the
    offline set is the built-ins whose class says ``offline``; the blocks' the same."""
    from controllers.blocks.registry import BLOCKS
    from filters.registry import OFFLINE_BUILTINS

    for reg in (REGISTRY, BLOCKS):
        for name, cls in reg.builtins.items():
            assert reg.params_class(name) is cls.Params, name
    assert {n for n, c in REGISTRY.builtins.items() if getattr(c, "offline", False)} == OFFLINE_BUILTINS


@pytest.mark.parametrize(
    "ep, match",
    [
        (
            _ep("broken", "no_such_pkg_xyz.mod:Thing"),
            r"^plug-in denoiser 'broken' \(entry point 'broken = no_such_pkg_xyz.mod:Thing' "
            r"\(group losim.denoisers\)\): cannot be loaded: ModuleNotFoundError: No module named 'no_such_pkg_xyz'$",
        ),
        (_ep("broken", f"{HERE}:NoSuchClass"), r"cannot be loaded: AttributeError: .*NoSuchClass"),
        (_ep("broken", f"{HERE}:NOT_A_CLASS"), r"NOT_A_CLASS' .*: not a usable denoiser: is a int, not a class$"),
        (
            _ep("drifted", f"{HERE}:_Drifted"),
            r"'drifted = tests.unit.filters.test_registry:_Drifted'.*: not a usable denoiser: "
            r"missing class attribute Params; .*transfer_function\(self\) does not match the protocol's "
            r"transfer_function\(self, axis=0\)",
        ),
        (_ep("broken", f"{HERE}:Misnamed"), r"its name attribute is 'other', not the entry-point name 'broken'"),
        (
            _ep("lowpass", f"{HERE}:Mine"),
            r"^plug-in denoiser 'lowpass' \(entry point 'lowpass = tests.unit.filters.test_registry:Mine' .*\): "
            r"its name clashes "
            r"with the built-in denoiser 'lowpass'; rename the entry point$",
        ),
    ],
)
def test_a_broken_plugin_gives_one_clear_message(ep: importlib.metadata.EntryPoint, match: str) -> None:
    reg = _registry(ep, _ep("mine", f"{HERE}:Mine"))
    with pytest.raises(PluginError, match=match) as exc:
        reg[ep.name]
    assert "\n" not in str(exc.value)
    assert reg["mine"] is Mine  # the others are not affected
    assert ep.name in reg.known()
    assert [str(e) for e in reg.problems()] == [str(exc.value)]


def test_two_plugins_claiming_one_name_are_refused() -> None:
    reg = _registry(_ep("mine", f"{HERE}:Mine"), _ep("mine", f"{HERE}:Misnamed"))
    with pytest.raises(PluginError, match="two entry points claim the name"):
        reg["mine"]


def test_an_import_error_inside_the_plugin_names_its_line(tmp_path, monkeypatch) -> None:
    (tmp_path / "badplug_xyz.py").write_text("import math\n\nx = 1 / 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = _registry(_ep("bad", "badplug_xyz:Thing"))
    with pytest.raises(PluginError, match=r"ZeroDivisionError: division by zero \(.*badplug_xyz.py:3\)$"):
        reg["bad"]
    sys.modules.pop("badplug_xyz", None)


def test_make_denoiser_reports_a_broken_plugin_against_denoiser_name(monkeypatch) -> None:
    reg = _registry(_ep("mine", f"{HERE}:Mine"), _ep("broken", "no_such_pkg_xyz:Thing"))
    monkeypatch.setattr("filters.registry.REGISTRY", reg)
    assert isinstance(make_denoiser(DenoiserConfig(name="mine"), FS), Mine)
    with pytest.raises(DenoiserSpecError, match="plug-in denoiser 'broken' .*No module named") as exc:
        make_denoiser(DenoiserConfig(name="broken"), FS)
    assert exc.value.key == "denoiser.name"
    with pytest.raises(DenoiserSpecError, match="unknown denoiser 'nope'; known: .*broken.*mine"):
        make_denoiser(DenoiserConfig(name="nope"), FS)


def test_builtin_error_messages_are_unchanged() -> None:
    with pytest.raises(DenoiserSpecError, match=r"^unknown denoiser 'nope'; known: kalman-ar2, kalman-colored, "):
        make_denoiser(DenoiserConfig(name="nope"), FS)
    with pytest.raises(DenoiserSpecError, match=r"^'lowpass' cannot take its model from the gyro$"):
        make_denoiser(DenoiserConfig(name="lowpass", params={"from_gyro": True}), FS)


# ------------------------------------------------------------------------ the spec


@pytest.mark.parametrize(
    "spec, name, params",
    [
        ("none", "none", {}),
        (" lowpass : cutoff_hz = 80 :order=4", "lowpass", {"cutoff_hz": 80, "order": 4}),
        ("kalman-ar2:from_gyro=true:steady_state=false", "kalman-ar2", {"from_gyro": True, "steady_state": False}),
        (
            "wavelet-causal:thresholds_dps=[0.1, 0.05]:wavelet=db4",
            "wavelet-causal",
            {"thresholds_dps": [0.1, 0.05], "wavelet": "db4"},
        ),
        ("x:noise_std_dps=null:", "x", {"noise_std_dps": None}),
        ("x:a=1.0e-05:b='1e-5'", "x", {"a": 1e-05, "b": "1e-5"}),
        # strict YAML: only decimal numbers and true/false; the rest stays a string
        (
            "x:a=0x10:b=yes:c=0o17:d=True:e=1_000:f=1e-3",
            "x",
            {"a": "0x10", "b": "yes", "c": "0o17", "d": "True", "e": "1_000", "f": 1e-3},
        ),
    ],
)
def test_parse_denoiser_spec(spec: str, name: str, params: dict) -> None:
    assert parse_denoiser_spec(spec) == (name, params)


@pytest.mark.parametrize(
    "spec, match",
    [
        ("", "no denoiser name"),
        (":cutoff_hz=1", "no denoiser name"),
        ("wavelet:level", r"^'wavelet:level': parameter 'level' is not key=value$"),
        ("lowpass:=3", "has no key"),
        ("lowpass:cutoff_hz=", r"parameter 'cutoff_hz' has no value \(write cutoff_hz=null for none\)"),
        ("lowpass:order=2:order=3", "given twice"),
        ("lowpass:order=[1", r"^'lowpass:order=\[1': unclosed bracket '\['"),
        ("lowpass:order=[1}", r"^'lowpass:order=\[1}': '}' closes a bracket of another kind"),
    ],
)
def test_a_bad_spec_says_what_is_wrong(spec: str, match: str) -> None:
    with pytest.raises(SpecError, match=match):
        parse_denoiser_spec(spec)


def test_split_and_overrides_round_trip() -> None:
    text = "none, wavelet-causal:thresholds_dps=[0.1,0.05]:levels=2,,lowpass:cutoff_hz=80"
    specs = split_denoiser_specs(text)
    assert specs == ["none", "wavelet-causal:thresholds_dps=[0.1,0.05]:levels=2", "lowpass:cutoff_hz=80"]
    with pytest.raises(SpecError, match="unclosed bracket"):
        split_denoiser_specs("a:x=[1,2")
    with pytest.raises(SpecError, match="without its opening bracket"):
        split_denoiser_specs("a:x=1]")
    from sim.core.scenario import parse_set

    values = {"f": 1e-5, "s": "1e-5", "t": True, "n": None, "l": [1, 2.5, "db4"], "y": "yes", "c": "a, b", "i": 3}
    for item in spec_overrides(values):
        path, value = parse_set(item)
        assert path[:2] == ["denoiser", "params"] and value == values[path[2]] and type(value) is type(values[path[2]])


def test_a_sweep_file_with_a_bad_spec_is_refused_when_it_loads(tmp_path) -> None:
    from models.base.errors import ScenarioError
    from sim.studies.sweep import load_sweep

    f = tmp_path / "s.yaml"
    f.write_text("scenario: x.yaml\ngrid: {duration_s: [1]}\ndenoisers: [none, 'lowpass:cutoff_hz']\n")
    with pytest.raises(ScenarioError, match="parameter 'cutoff_hz' is not key=value") as exc:
        load_sweep(f)
    assert exc.value.key == "denoisers.1"
