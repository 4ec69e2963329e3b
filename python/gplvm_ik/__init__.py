"""gplvm_ik: natural inverse kinematics learned from motion capture.

A scaled Gaussian Process Latent Variable Model of poses (docs: method.md)
with its hot paths in C++ (the private module ``gplvm_ik._core``).
"""

from gplvm_ik._core import FileFormatError, NumericalError
from gplvm_ik._core import __version__ as __version__
from gplvm_ik._extras import MissingExtraError
from gplvm_ik.ik import IKResult, IKSolver, IKStream, IKStreams, TrajectoryResult, pose_objective
from gplvm_ik.gltf import write_gltf
from gplvm_ik.bvh import BvhError, write_bvh
from gplvm_ik.cpp_package import cmake_dir, include_dir
from gplvm_ik.mocap import Motion, PoseData, load_bvh
from gplvm_ik.model_rig import ModelRig
from gplvm_ik.model import (ScaledGPLVM, gpdm_objective, initial_inducing, lle_weights, sgplvm_objective,
                            topology_objective, topology_prior_weights)
from gplvm_ik.hierarchical import HierarchicalGPLVM, body_parts, load_model
from gplvm_ik.selection import Selection, select
from gplvm_ik.skeleton import Skeleton
from gplvm_ik import baselines, datasets, evaluation, missing, selection  # submodules reachable as gplvm_ik.NAME

__all__ = [
    "baselines",
    "datasets",
    "evaluation",
    "missing",
    "selection",
    "BvhError",
    "FileFormatError",
    "HierarchicalGPLVM",
    "IKResult",
    "IKSolver",
    "IKStream",
    "IKStreams",
    "MissingExtraError",
    "ModelRig",
    "Motion",
    "NumericalError",
    "PoseData",
    "ScaledGPLVM",
    "Selection",
    "Skeleton",
    "TrajectoryResult",
    "cmake_dir",
    "include_dir",
    "body_parts",
    "load_bvh",
    "load_model",
    "pose_objective",
    "gpdm_objective",
    "lle_weights",
    "topology_objective",
    "topology_prior_weights",
    "select",
    "sgplvm_objective",
    "initial_inducing",
    "write_bvh",
    "write_gltf",
]
