"""Built-in kincal plugins (shipped as ``kincal.plugins``)."""
