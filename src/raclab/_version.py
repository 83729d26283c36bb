"""raclab's version, in a module of its own so that nothing imports the package for it.

The one place the version is written: pyproject.toml reads it from here
(``[tool.setuptools.dynamic]``) for the package's metadata.
"""

__version__ = "0.1.0"
