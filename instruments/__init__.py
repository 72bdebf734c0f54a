"""Built-in instruments (shipped as ``kincal.instruments``), each a plugin module."""
