"""Atheris (libFuzzer for Python): the BVH reader, gplvm_ik.load_bvh, and
the feature extraction behind it. A file must load to finite values or raise
BvhError (to_features: ValueError) with a one-line message; anything else is
a finding. Usage (make fuzz / make sanitize):
    python tests/fuzz/fuzz_bvh.py CORPUS_DIR -max_total_time=60
"""

import math
import os
import sys
import tempfile

import atheris

with atheris.instrument_imports():
    import numpy as np

    import gplvm_ik

PATH = os.path.join(tempfile.mkdtemp(prefix="fuzz_bvh"), "input.bvh")


def one_line(e):
    if not str(e) or "\n" in str(e):
        raise AssertionError(f"unclear error: {e!r}")


def test_one_input(data: bytes) -> None:
    with open(PATH, "wb") as f:
        f.write(data)
    try:
        motion = gplvm_ik.load_bvh(PATH)
    except gplvm_ik.BvhError as e:
        one_line(e)
        return
    if not (np.all(np.isfinite(motion.values)) and np.all(np.isfinite(motion.offsets))
            and math.isfinite(motion.frame_time)):
        raise AssertionError("a loaded motion holds non-finite numbers")
    try:
        poses = motion.to_features()
    except ValueError as e:
        one_line(e)
        return
    if not np.all(np.isfinite(poses.Y)):
        raise AssertionError("features hold non-finite numbers")


if __name__ == "__main__":
    np.seterr(over="raise", invalid="raise", divide="raise", under="ignore")
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()
