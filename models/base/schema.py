"""Shared base for every scenario section: strict pydantic models with units in key names.

Every section of a scenario (``gimbal``, ``motor``, ``gyro``, ...) is a subclass of
:class:`StrictModel`: unknown keys are refused, values are validated on assignment, and
non-finite floats are refused everywhere (``allow_inf_nan=False``).  Each field carries a
``description``; ``docs/scenario-reference.md`` is generated from them.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["StrictModel", "NonNeg", "Pos", "Frac"]


class StrictModel(BaseModel):
    """Base model of every scenario section: extra keys forbidden, floats must be finite."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        validate_assignment=True,
        frozen=False,
        use_attribute_docstrings=False,
    )


#: A finite float >= 0.
NonNeg = Annotated[float, Field(ge=0.0)]
#: A finite float > 0.
Pos = Annotated[float, Field(gt=0.0)]
#: A finite float in [0, 1).
Frac = Annotated[float, Field(ge=0.0, lt=1.0)]
