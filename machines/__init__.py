"""The machine descriptions bundled with kincal (shipped as ``kincal.machines``)."""
