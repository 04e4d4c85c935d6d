"""Build the one compiled kernel; everything else is declared in pyproject.toml."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "fingerdrive._sleeve",
            ["src/fingerdrive/_sleeve.c"],
            # No FMA contraction: every build rounds the sleeve test the same way.
            extra_compile_args=["-O2", "-ffp-contract=off"],
        )
    ]
)
