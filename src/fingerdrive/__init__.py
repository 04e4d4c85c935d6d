"""fingerdrive: drive mobile robots by drawing routes with a finger.

An implementation of Hwang, Arkin & Kwon, "Mobile robots at your fingertip: Bezier curve on-line
trajectory generation for supervisory control" (IROS 2003). The core needs only NumPy; plots, the web
server, DDS and recording are imported where they are used.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("fingerdrive")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
