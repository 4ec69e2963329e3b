"""Writes the type stubs of a freshly built ``gplvm_ik._core`` (run by the
build, python/bindings/CMakeLists.txt): ``python generate_stubs.py STAGE OUT``.

STAGE holds ``gplvm_ik/__init__.py`` (empty) and the built module, so the
stubs describe the bindings, not whatever gplvm_ik is installed. STAGE goes
first on ``sys.path`` and the environment's own path stays behind it: pip's
isolated build finds its build requirements (pybind11-stubgen, numpy)
through PYTHONPATH, which a replaced PYTHONPATH would hide.
"""

import sys

from pybind11_stubgen import main

if __name__ == "__main__":
    stage, out = sys.argv[1:3]
    sys.path.insert(0, stage)
    main(["gplvm_ik._core", "-o", out, "--exit-code"])
