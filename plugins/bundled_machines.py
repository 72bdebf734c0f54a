"""The machines shipped with kincal (``machines/``, installed as ``kincal.machines``)."""

from __future__ import annotations

from pathlib import Path

from kincal.plugin import hookimpl

# plugins/ and machines/ are siblings both in the source tree and in the installed package
# (kincal/plugins, kincal/machines), so the folder is found from this file in either case.
MACHINES = Path(__file__).resolve().parent.parent / "machines"


@hookimpl
def kincal_machine_dirs() -> list[Path]:
    return [MACHINES]
