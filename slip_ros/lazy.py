"""A package's names imported from its modules when first used (PEP 562).

The node packages export their node class and ``main`` this way, so that their parts
without ROS import without rclpy; ``analysis`` and ``studies.figures`` so that a command
imports only the modules it uses.
"""

from __future__ import annotations

import importlib
import sys
from typing import Callable

__all__ = ["lazy_exports"]


def lazy_exports(package: str, homes: dict[str, str]) -> tuple[Callable, Callable]:
    """The ``__getattr__`` and ``__dir__`` of the package named ``package``: each name of
    ``homes`` (name -> the package's module holding it, relative) is imported from its
    module when first used; any other name is an AttributeError."""

    def __getattr__(name: str):
        if name not in homes:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f".{homes[name]}", package), name)

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(homes))

    return __getattr__, __dir__
