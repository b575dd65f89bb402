"""The version of virtual_lab (a module of its own so that every layer can name it without
importing the package root, which loads the public API)."""

__version__ = "0.1.0"
