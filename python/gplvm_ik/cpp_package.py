"""Where an installed gplvm_ik keeps its C++ package, for C++ hosts.

Every install of the Python package (the wheel, ``pip install .``) also
holds the C++ library: its headers, the static ``libgplvm_ik.a`` the module
was linked from, and its CMake config, inside the package folder
(``gplvm_ik/include``, ``gplvm_ik/lib``). A host's CMake finds it with

    cmake -Dgplvm_ik_DIR="$(python -c 'import gplvm_ik; print(gplvm_ik.cmake_dir())')" ...

and ``find_package(gplvm_ik CONFIG REQUIRED)``. The library's own
dependencies are the host's to provide, as for a source install: Eigen's
headers, and NLopt and LAPACK to link (``find_dependency`` looks for them;
on Debian libeigen3-dev, libnlopt-dev, libopenblas-dev). The copies of
NLopt and OpenBLAS that the repaired wheel carries in ``gplvm_ik.libs/`` are
for the Python module only.
"""

import pathlib

_PACKAGE = pathlib.Path(__file__).resolve().parent


def _folder(*parts: str, what: str) -> pathlib.Path:
    folder = _PACKAGE.joinpath(*parts)
    if not folder.is_dir():
        raise FileNotFoundError(f"this install of gplvm_ik has no {what} ({folder} is missing): it was built without "
                                "the C++ package (install.components in pyproject.toml holds 'cpp' in every "
                                "release); reinstall it with pip")
    return folder


def cmake_dir() -> pathlib.Path:
    """The folder holding ``gplvm_ikConfig.cmake`` (give it to CMake as ``gplvm_ik_DIR``)."""
    return _folder("lib", "cmake", "gplvm_ik", what="CMake config")


def include_dir() -> pathlib.Path:
    """The folder holding the C++ headers (``#include <gplvm_ik/gplvm_ik.hpp>``)."""
    return _folder("include", what="C++ headers")
