"""The version of cfframe, in a module of its own.

Every core module that records the version (provenance, ``--version``) imports it from here,
so nothing in the core needs the package face ``cfframe/__init__``, which sits on top.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
