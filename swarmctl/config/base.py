"""What every config section shares: the refusal type, the strict pydantic base, the
finite-number check."""
from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict

G_MPS2 = 9.81

Vec3 = tuple[float, float, float]


class ConfigError(ValueError):
    """A config refused, with the file and field in the message."""


class _Model(BaseModel):
    # allow_inf_nan=False: a NaN or inf in any float field is refused as "not a finite
    # number" (with it allowed, NaN fails gt/ge bounds with a misleading message, or passes)
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _finite(v):
    if isinstance(v, (int, float)) and not math.isfinite(v):
        raise ValueError("must be a finite number")
    if isinstance(v, (tuple, list)) and any(not math.isfinite(x) for x in v):
        raise ValueError("must be finite numbers")
    return v
