"""Build the compiled kernels; everything else is declared in pyproject.toml."""

from pathlib import Path

from Cython.Build import cythonize
from setuptools import Extension, setup

# No FMA contraction: every build rounds the same way, so results do not depend on the CPU.
FLAGS = ["-O2", "-ffp-contract=off", "-fno-math-errno"]
# The on-line engine: Cython's pure-Python mode, each module compiled from its .py (with its .pxd).
# layout.py and libm.py stay Python: interpreted, they stand in for layout.pxd and libm.pxd; the
# tracker and the parameter objects are plain Python around the engine.
ONLINE = Path("src/fingerdrive/online")
KEEP_PYTHON = {"__init__.py", "layout.py", "libm.py", "tracker.py", "schema_params.py", "shield_params.py"}
ENGINE = [
    Extension(f"fingerdrive.online.{p.stem}", [str(p)], extra_compile_args=[*FLAGS, "-O3"])
    for p in sorted(ONLINE.glob("*.py"))
    if p.name not in KEEP_PYTHON
]

setup(
    ext_modules=[
        Extension("fingerdrive.planning._sleeve", ["src/fingerdrive/planning/_sleeve.c"], extra_compile_args=FLAGS),
        *cythonize(
            ENGINE,
            compiler_directives={
                "language_level": 3,
                "boundscheck": False,
                "wraparound": False,
                "cdivision": True,
                "initializedcheck": False,
            },
        ),
    ]
)
