"""sqgrasp: GraspIt!-grade Barrett-hand grasp testing on superquadrics and any triangle mesh, the
Ferrari-Canny epsilon quality, and the SVM learning and planning of Pelossof et al. (ICRA 2004)."""

from __future__ import annotations

from .hand import MATERIALS, Hand, barrett_hand, hand, hands, load_hand, static_friction
from .mesh import Mesh
from .objects import GraspObject, MeshObject, ObjectSpec
from .loading import load_mesh
from .points import PointCloud, load_points
from .shapes import Superquadric, paper_training_set
from .composite import CompositeObject
from .features import FEATURE_LAYOUT, FEATURE_NAMES, grasp_features, grasp_from_features
from .sampling import GraspSet, SamplingProtocol, fig3_protocol, noise_protocol, paper_protocol
from .tester import STATUS_NAMES, BatchResult, GraspResult, GraspTester
from . import quality, viz
from . import fit
from .generation import generate
from .dataset import load_dataset

__all__ = ["quality", "viz", "fit", "Mesh", "GraspObject", "MeshObject", "ObjectSpec", "load_mesh", "load_points", "PointCloud", "Superquadric", "CompositeObject",
           "paper_training_set", "__version__",
           "MATERIALS", "Hand", "barrett_hand", "hand", "hands", "load_hand", "static_friction"]

# Learning and planning import scikit-learn (about a second), so they load on first use.
_LAZY = {
    "GraspQualityModel": "learn", "load_model": "learn", "save_model": "learn", "train_model": "learn",
    "PlannedGrasp": "planner", "plan_grasp": "planner", "plan_grasps": "planner", "plan_and_test": "planner",
    "plan": "planning", "PlannedObjectGrasp": "planning", "search_grasps": "search", "SearchResult": "search",
}
__all__ += ["FEATURE_LAYOUT", "FEATURE_NAMES", "grasp_features", "grasp_from_features", "GraspSet",
            "SamplingProtocol", "fig3_protocol", "noise_protocol", "paper_protocol",
            "STATUS_NAMES", "BatchResult", "GraspResult", "GraspTester", "generate", "load_dataset", *_LAZY]


def _package_version() -> str:
    # importlib.metadata costs ~50 ms to import, paid by every worker process of a dataset run that
    # never asks for the version: it is looked up on first use.
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("sqgrasp")
    except PackageNotFoundError:  # running from a source tree without an install
        return "0.0.0"


def __getattr__(name: str) -> object:
    if name == "__version__":
        globals()["__version__"] = v = _package_version()
        return v
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'sqgrasp' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f".{module}", __name__), name)
