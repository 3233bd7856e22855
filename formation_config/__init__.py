"""Formation graphs: file format, validation, shape generators, editor commands, drawings."""

from vessel.native import install as _install_native

_install_native()  # the compiled hot path, when its build matches the sources (vessel/native.py)
