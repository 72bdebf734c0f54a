"""Where a ``results.json`` came from: when, by which kincal, from which command line and input files.

Each input file is named as the run used it and identified by the SHA-256 of its bytes, so a
reader can check that a report belongs to the files at hand (``sha256sum FILE``). The inputs are
the experiment file, the machine's YAML and URDF, and the measured readings: each set-up's
measurement file (measured experiments only; a simulation reads none) or its postures file, and
the held-out readings' files (``--validate``).
"""

from __future__ import annotations

import hashlib
import os
import shlex
import sys
from collections.abc import Sequence
from datetime import datetime, UTC
from pathlib import Path
from typing import Any

from kincal.identification.pipeline import Identification

CHUNK = 1 << 20
"""Bytes read at a time while hashing."""


def sha256_of(path: Path) -> str:
    """The SHA-256 of a file's bytes, as 64 hex digits."""
    digest = hashlib.sha256()
    with path.open("rb") as stream:
        for block in iter(lambda: stream.read(CHUNK), b""):
            digest.update(block)
    return digest.hexdigest()


def input_files(result: Identification) -> list[tuple[str, Path]]:
    """``(role, path)`` of every file the run read, each once, in the order: experiment, machine, urdf, readings, held-out readings."""
    experiment = result.experiment
    candidates: list[tuple[str, Path | None]] = [
        ("experiment", experiment.path), ("machine", experiment.machine.source), ("urdf", experiment.machine.urdf_path),
    ]
    for entry in experiment.setups:
        if entry.postures is not None:
            candidates.append((f"postures {entry.label}", entry.postures.measurements.path))
        elif not experiment.simulated:
            candidates.append((f"measurements {entry.label}", entry.measurements))
    candidates += [(f"held-out {label}", path) for validation in result.validations for label, path in validation.files.items()]
    found, seen = [], set()
    for role, path in candidates:
        if path is None or not Path(path).is_file():
            continue
        key = Path(path).resolve()
        if key not in seen:
            seen.add(key)
            found.append((role, Path(path)))
    return found


def command_line(argv: Sequence[str] | None = None) -> str:
    """The command line as a shell would take it; the ``kincal`` script is named ``kincal``.

    Args:
        argv: the arguments, program first (default ``sys.argv``: the process that writes the results).
    """
    argv = list(sys.argv if argv is None else argv)
    if argv and os.path.basename(argv[0]) == "kincal":
        argv[0] = "kincal"
    return shlex.join(argv)


def provenance(result: Identification, version: str, argv: Sequence[str] | None = None) -> dict[str, Any]:
    """The ``provenance`` section of ``results.json`` (``docs/results-schema.md``).

    Args:
        result: the identification.
        version: the kincal version that wrote it.
        argv: the command line, program first (default ``sys.argv``).
    """
    return {
        "written": datetime.now(UTC).isoformat(timespec="seconds"),
        "kincal_version": version,
        "command_line": command_line(argv),
        "python": sys.version.split()[0],
        "inputs": [{"role": role, "path": str(path), "sha256": sha256_of(path), "bytes": path.stat().st_size}
                   for role, path in input_files(result)],
    }
