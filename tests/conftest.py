"""Shared fixtures: the course parameters, the reference model, and parameter variations."""

from __future__ import annotations

import numpy as np
import pytest

import labkit
from tests import reference


@pytest.fixture(scope="session")
def params() -> labkit.Params:
    """Table 1 of the exercise, from params.yaml."""
    return labkit.load_params()


@pytest.fixture(scope="session")
def model() -> labkit.LinearModel:
    """The instructor reference LinearModel."""
    return reference.model()


def parameter_sets(base: labkit.Params, seed: int = 11) -> dict[str, labkit.Params]:
    """Parameter sets the physics is checked on: Table 1, the exercise's variations, a random one."""
    rng = np.random.default_rng(seed)
    values = {k: v * rng.uniform(0.7, 1.3) for k, v in base.to_dict().items() if k != "l2t"}
    return {
        "table1": base,
        "com_0.5": base.with_trailer_com(0.5),
        "heavy_trailer": base.scale_trailer(2),
        "com_0.5_heavy": base.with_trailer_com(0.5).scale_trailer(2),
        "com_behind_axle": base.with_trailer_com(-0.8),
        "random": base.replace(**values, l2t=rng.uniform(-0.5, 1.0)),
    }
