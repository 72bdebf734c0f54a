"""Bounded work: ceilings on the readings and EIJ grid nodes of an identification, and what it will cost.

An identification holds, per sample, the machine's configuration, its EIJ and the closure
sensitivities, and ``M`` has one row per reading; an EIJ grid holds ``6 · n_e`` coefficients
and their interpolation per node. Measured on the bundled machines (``benchmarks/`` and
``docs/limits.md``), that is about

    memory ≈ 0.15 GB + 4 kB · samples + 40 kB · grid nodes + 24 B · readings · parameters
    time   ≈ (0.12 ms · samples + 0.4 ms · grid nodes) · (1 + K)     (K-fold cross-validation)

on one core; an estimate to within a factor of about 3 (more for a very large machine). An
identification past :data:`MAX_READINGS` readings or :data:`MAX_GRID_NODES` nodes is refused
before any work with the estimate and the way to allow it (the experiment's ``limits`` block,
or ``--max-readings`` / ``--max-grid-nodes``); one whose estimate passes :data:`NOTE_MEMORY` or
:data:`NOTE_SECONDS` gets a note with the estimate before it starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from kincal.errors import ConfigError

if TYPE_CHECKING:
    from kincal.identification.experiment import Experiment

MAX_READINGS = 500_000
"""Default ceiling on the scalar readings of an identification (about 2.7 GB and 2 min for a ball bar)."""
MAX_GRID_NODES = 50_000
"""Default ceiling on the nodes of an EIJ grid (about 2 GB and 20 s)."""
NOTE_MEMORY = 1e9
"""An estimate above this many bytes is printed before the work starts."""
NOTE_SECONDS = 60.0
"""An estimate above this many seconds is printed before the work starts."""

BASE_MEMORY = 0.15e9
MEMORY_PER_SAMPLE = 4e3
MEMORY_PER_NODE = 40e3
MEMORY_PER_COEFFICIENT = 24.0
SECONDS_PER_SAMPLE = 0.12e-3
SECONDS_PER_NODE = 0.4e-3


@dataclass(frozen=True)
class Limits:
    """The ceilings of one identification (the experiment's ``limits`` block).

    Attributes:
        readings: the most scalar readings (samples times values per sample, every set-up).
        grid_nodes: the most nodes of an EIJ grid.
    """

    readings: int = MAX_READINGS
    grid_nodes: int = MAX_GRID_NODES


@dataclass(frozen=True)
class WorkEstimate:
    """What an identification will hold and take (the module docstring's model).

    Attributes:
        samples: samples of every set-up.
        readings: scalar readings.
        parameters: columns of ``M``.
        grid_nodes: EIJ grid nodes (0 for the exact EIJ).
        memory: bytes, roughly.
        seconds: wall time on one core, roughly.
    """

    samples: int
    readings: int
    parameters: int
    grid_nodes: int
    memory: float
    seconds: float

    @property
    def large(self) -> bool:
        """Whether the estimate is worth telling the user before the work starts."""
        return self.memory > NOTE_MEMORY or self.seconds > NOTE_SECONDS

    def describe(self) -> str:
        """``12,000 readings (12,000 samples), 43 parameters[, a 252-node EIJ grid]: about 0.5 GB of memory and 20 s``."""
        grid = f", a {self.grid_nodes:,}-node EIJ grid" if self.grid_nodes else ""
        return (f"{self.readings:,} readings ({self.samples:,} samples), {self.parameters} parameters{grid}: "
                f"about {_size(self.memory)} of memory and {_duration(self.seconds)}")


def _size(size: float) -> str:
    return f"{size / 1e6:,.0f} MB" if size < 1e9 else f"{size / 1e9:,.3g} GB" if size < 1e12 else f"{size / 1e12:,.3g} TB"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.2g} s"
    if seconds < 7200:
        return f"{seconds / 60:.2g} min"
    if seconds < 3 * 86400:
        return f"{seconds / 3600:.3g} h"
    return f"{seconds / 86400:,.3g} days"


def estimate_work(experiment: Experiment) -> WorkEstimate:
    """The :class:`WorkEstimate` of an experiment, from its set-ups, parameters and EIJ method."""
    samples = sum(entry.setup.samples for entry in experiment.setups)
    readings = sum(entry.setup.samples * entry.instrument.reading_size for entry in experiment.setups)
    parameters = len(experiment.parameters)
    nodes = math.prod(experiment.grid_shape) if experiment.eij_method == "grid" else 0
    memory = BASE_MEMORY + MEMORY_PER_SAMPLE * samples + MEMORY_PER_NODE * nodes + MEMORY_PER_COEFFICIENT * readings * parameters
    seconds = (SECONDS_PER_SAMPLE * samples + SECONDS_PER_NODE * nodes) * (1 + (experiment.cross_validate or 0))
    return WorkEstimate(samples, readings, parameters, nodes, memory, seconds)


def check_limits(experiment: Experiment) -> WorkEstimate:
    """The experiment's work estimate, once its readings and grid nodes are within its :class:`Limits`.

    Raises:
        ConfigError: past a ceiling; the message gives the estimate and how to raise the ceiling.
    """
    estimate = estimate_work(experiment)
    limits = experiment.limits
    where = str(experiment.path)
    if estimate.readings > limits.readings:
        raise ConfigError(
            f"{estimate.describe()}; that is more than the ceiling of {limits.readings:,} readings: measure fewer samples, "
            f"or allow it with 'limits: {{readings: {estimate.readings}}}' in the experiment or --max-readings {estimate.readings}", where,
        )
    if estimate.grid_nodes > limits.grid_nodes:
        raise ConfigError(
            f"the EIJ grid {list(experiment.grid_shape)} has {estimate.grid_nodes:,} nodes, more than the ceiling of "
            f"{limits.grid_nodes:,} ({estimate.describe()}): use fewer nodes or 'eij: exact', or allow it with "
            f"'limits: {{grid_nodes: {estimate.grid_nodes}}}' in the experiment or --max-grid-nodes {estimate.grid_nodes}", f"{where}: eij.shape",
        )
    return estimate
