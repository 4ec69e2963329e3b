"""The public names other programs call, reachable after a plain import."""

import subprocess
import sys


def test_public_names_after_import_gplvm_ik():
    code = (
        "import gplvm_ik\n"
        "names = ['ScaledGPLVM', 'sgplvm_objective', 'Skeleton', 'load_bvh', 'Motion', 'PoseData', 'write_bvh',\n"
        "         'IKSolver', 'IKResult', 'TrajectoryResult', 'NumericalError', 'FileFormatError', 'BvhError',\n"
        "         'gpdm_objective', 'lle_weights', 'topology_objective', 'topology_prior_weights']\n"
        "assert all(hasattr(gplvm_ik, n) for n in names)\n"
        "assert callable(gplvm_ik.baselines.DLSSolver) and callable(gplvm_ik.datasets.synthetic_catches)\n"
        "assert issubclass(gplvm_ik.NumericalError, ValueError) and issubclass(gplvm_ik.FileFormatError, ValueError)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
