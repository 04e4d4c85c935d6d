"""Build the compiled kernels; everything else is declared in pyproject.toml."""

from setuptools import Extension, setup

# No FMA contraction: every build rounds the same way, so results do not depend on the CPU.
FLAGS = ["-O2", "-ffp-contract=off", "-fno-math-errno"]

setup(
    ext_modules=[
        Extension("fingerdrive._sleeve", ["src/fingerdrive/_sleeve.c"], extra_compile_args=FLAGS),
        Extension("fingerdrive._tick", ["src/fingerdrive/_tick.c"], extra_compile_args=FLAGS),
    ]
)
