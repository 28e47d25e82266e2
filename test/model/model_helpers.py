"""Helpers (not fixtures) shared by the physics tests of crane_sim.model."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from crane_sim.model.params import DutyCycle, DynamicsParams

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config'
PAPER = CONFIG / 'paper_cycle.yaml'
BODIES = tuple(CONFIG / 'loads' / f'paper_body_{i}.yaml' for i in (1, 2, 3))

G = 9.81
MASS = 50.0
K_ROPE = 1.0e5
L0 = 1.50
# Pendulum length of the hanging load: the unstretched rope plus its static stretch m g / k.
L_STATIC = L0 + MASS * G / K_ROPE

# Tight integration used by the invariant checks (section 8: "at tight tolerance").
TIGHT = {'integrator.rtol': 1e-11, 'integrator.atol': 1e-12}


def dynamics(**flat: Any) -> DynamicsParams:
    """DynamicsParams over the schema defaults; keyword names use '__' for the dots."""
    return DynamicsParams.from_parameters({k.replace('__', '.'): v for k, v in flat.items()})


def at_rest() -> DutyCycle:
    """A duty cycle without pulses: the crane stands still."""
    return DutyCycle.from_parameters({})



def zero_crossings(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Times where x changes sign, by linear interpolation between samples (s)."""
    i = np.nonzero(np.sign(x[1:]) != np.sign(x[:-1]))[0]
    return t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])
