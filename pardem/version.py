"""pardem's version (the package's ``__version__``; pyproject.toml carries the same number)."""

__version__ = "0.1.0"
