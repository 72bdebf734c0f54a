"""Shared fixtures and the hypothesis profiles (``HYPOTHESIS_PROFILE=ci`` is the fast one)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("ci", max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))

REPO = Path(__file__).resolve().parent.parent
MACHINES = REPO / "machines"
DATASETS = REPO.parent / "shared" / "datasets"


@pytest.fixture(scope="session")
def tsai():
    """The bundled Tsai PKM and its kinematics, built once per test session."""
    from kincal import Kinematics, load_machine

    machine = load_machine(MACHINES / "tsai_pkm" / "tsai_pkm.yaml")
    return machine, Kinematics(machine)


@pytest.fixture(scope="session")
def arm6r():
    """The bundled 6R arm (a bare URDF) and its kinematics."""
    from kincal import Kinematics, load_machine

    machine = load_machine(MACHINES / "arm6r" / "arm6r.urdf")
    return machine, Kinematics(machine)
