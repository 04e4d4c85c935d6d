"""The on-line engine: one 5 ms tick of the whole fleet, written once in typed Python.

The modules are Cython's pure-Python mode: compiled at install (the fast path), and runnable as they
are, interpreted, as the readable reference. ``layout.pxd`` lays out the buffers; ``scene`` holds what
a tick sees; ``curve`` follows the path (eq. 5, the nearest point); ``schemas`` the motor schemas;
``reference`` eqs. 8-10; ``shield`` the last check of the command; ``plant`` the PD and the dynamics;
``tick`` puts them together.
"""

import os as _os

# FINGERDRIVE_ENGINE=interpreted runs every module of this package from its .py, as plain Python, even
# where the compiled extension is installed beside it: the readable reference, for tests and debugging.
INTERPRETED = _os.environ.get("FINGERDRIVE_ENGINE") == "interpreted"

if INTERPRETED:
    import importlib.abc as _abc
    import importlib.util as _util
    import sys as _sys

    class _FromSource(_abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):  # type: ignore[no-untyped-def]
            if not name.startswith(__name__ + "."):
                return None
            source = _os.path.join(_os.path.dirname(__file__), name.rsplit(".", 1)[1] + ".py")
            return _util.spec_from_file_location(name, source) if _os.path.exists(source) else None

    _sys.meta_path.insert(0, _FromSource())
