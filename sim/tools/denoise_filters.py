"""The denoisers of the offline denoise study: specs, construction, application to a record.

Holds :class:`DenoiserSpec` and :func:`parse_denoisers` (``name[:key=value]...``, values
parsed as YAML, as ``losim compare``), :func:`nominal_plant` (the seed loop's elevation
axis), :func:`colored_params` and :func:`build_denoiser` (a registered denoiser made with
the record's noise model and the plant), :func:`apply_denoiser` (a 1-D record in deg/s).

* ``kalman-ar2`` and ``kalman-colored`` need a noise model, given by the caller
  (:mod:`sim.tools.denoise_study`: the preset's, or a fit to the record);
* ``kalman-colored`` needs a plant: the seed loop's elevation axis
  (``scenarios/paper_rate_noise.yaml``) with a white disturbance torque of
  :data:`NOMINAL_DISTURBANCE_NM_RTHZ`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from filters.base import LTIDenoiser
from filters.kalman_ar2 import kalman_ar2_params_from_ar
from filters.kalman_colored_model import ColoredPlantParams
from filters.lti_run import run_lti
from filters.registry import REGISTRY, denoiser_class
from filters.spec import parse_denoiser_spec
from models.base.errors import ScenarioError
from models.base.schema import error_key, error_message
from models.gyro import ARNoise

__all__ = [
    "DEFAULT_DENOISERS",
    "NOMINAL_DISTURBANCE_NM_RTHZ",
    "PAPER_SCENARIO",
    "DenoiserSpec",
    "parse_denoisers",
    "nominal_plant",
    "colored_params",
    "build_denoiser",
    "apply_denoiser",
]

DEFAULT_DENOISERS: tuple[str, ...] = ("kalman-ar2", "wavelet", "wavelet-causal", "kalman-colored")
NOMINAL_DISTURBANCE_NM_RTHZ = 1e-4
PAPER_SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "paper_rate_noise.yaml"


# ------------------------------------------------------------------------ denoisers


@dataclass(frozen=True)
class DenoiserSpec:
    """A denoiser name and the parameters given beside it."""

    name: str
    overrides: dict[str, Any] = field(default_factory=dict)


def parse_denoisers(specs: list[str]) -> list[DenoiserSpec]:
    """``name[:key=value]...`` each; refuses unknown names and malformed parameters (``--denoisers``)."""
    out = []
    for spec in specs:
        try:
            name, over = parse_denoiser_spec(spec)
            denoiser_class(name)  # unknown name, broken plug-in
        except ValueError as exc:  # SpecError, DenoiserSpecError
            raise ScenarioError("denoise", "--denoisers", str(exc)) from None
        out.append(DenoiserSpec(name, over))
    if not out:
        raise ScenarioError("denoise", "--denoisers", "no denoiser given")
    return out


def nominal_plant() -> ColoredPlantParams:
    """The seed loop's elevation axis (``scenarios/paper_rate_noise.yaml``), voltage amplifier."""
    from sim.core.resolve import resolve
    from sim.core.scenario import load_scenario

    built = resolve(load_scenario(PAPER_SCENARIO, []), PAPER_SCENARIO)
    lp = built.loops["elevation"]
    return ColoredPlantParams.from_loop_parts(lp.plant, lp.motor, lp.amplifier)


def colored_params(noise: ARNoise, fs: float, plant: ColoredPlantParams, dist: float) -> dict[str, Any]:
    """``kalman-colored`` parameters: ``plant`` with disturbance ``dist`` N·m/rtHz, the AR noise at ``fs``."""
    return {
        "plants": [plant.model_dump()],
        "disturbance_torque_nm_rthz": dist,
        "noise_model": "ar",
        "ar_coefficients": list(noise.coefficients),
        "ar_driving_std_dps": noise.driving_std_dps,
        "model_sample_hz": fs,
        "white_std_dps": noise.white_floor_std_dps,
    }


def build_denoiser(spec: DenoiserSpec, fs: float, noise: ARNoise, plant: ColoredPlantParams) -> Any:
    """The denoiser of ``spec`` at ``fs``, one axis; bad parameters are ``--denoisers`` errors."""
    cls = REGISTRY[spec.name]
    base: dict[str, Any] = {}
    if spec.name == "kalman-ar2":
        base = kalman_ar2_params_from_ar(noise, fs).model_dump()
    elif spec.name == "kalman-colored":
        base = colored_params(noise, fs, plant, NOMINAL_DISTURBANCE_NM_RTHZ)
    try:
        return cls(cls.Params(**{**base, **spec.overrides}), fs, 1)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = error_key(err)  # empty for a check across parameters
        msg = error_message(err)
        what = f"{spec.name}: {loc}: {msg}" if loc else f"{spec.name}: {msg}"
        raise ScenarioError("denoise", "--denoisers", what) from None
    except ValueError as exc:
        raise ScenarioError("denoise", "--denoisers", f"{spec.name}: {exc}") from None


def apply_denoiser(den: Any, x_dps: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
    """Denoise a 1-D record in deg/s (the loop's unit is rad/s); ``u[k]`` is the drive held over tick k."""
    xr = np.radians(np.asarray(x_dps, dtype=float))
    if isinstance(den, LTIDenoiser):
        up = None if u is None else np.concatenate([[0.0], np.asarray(u, dtype=float)[:-1]])
        return np.degrees(run_lti(den, xr, up))
    return np.degrees(den.process(xr[:, None, None])[:, 0, 0])
