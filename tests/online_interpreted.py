"""The engine's modules run interpreted, beside the compiled ones, for the stage tests: loaded by path
from their .py files (a compiled extension sits next to each)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import fingerdrive.online

PACKAGE = "fingerdrive.online"
SOURCE = Path(fingerdrive.online.__file__).parent


def load(name: str) -> ModuleType:
    """``fingerdrive.online.<name>`` executed from its .py."""
    spec = importlib.util.spec_from_file_location(f"{PACKAGE}.{name}", SOURCE / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def interpreted(name: str, *deps: str) -> tuple[ModuleType, dict[str, ModuleType]]:
    """``name`` interpreted, importing the interpreted ``deps`` (each loaded in order while
    ``sys.modules`` names it; ``sys.modules`` is put back afterwards), and those deps."""
    saved = {d: sys.modules.get(f"{PACKAGE}.{d}") for d in deps}
    loaded: dict[str, ModuleType] = {}
    try:
        for d in deps:
            loaded[d] = sys.modules[f"{PACKAGE}.{d}"] = load(d)
        return load(name), loaded
    finally:
        for d, module in saved.items():
            if module is None:
                sys.modules.pop(f"{PACKAGE}.{d}", None)
            else:
                sys.modules[f"{PACKAGE}.{d}"] = module
