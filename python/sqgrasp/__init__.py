"""sqgrasp: GraspIt!-grade Barrett-hand grasp testing on superquadrics and any triangle mesh, the
Ferrari-Canny epsilon quality, and the SVM learning and planning of Pelossof et al. (ICRA 2004)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from . import generate  # a callable module: sqgrasp.generate(protocol, out, ...) runs generate.generate
from .dataset import load_dataset
from .mesh import Mesh
from .shapes import Superquadric, paper_training_set

try:
    __version__ = version("sqgrasp")
except PackageNotFoundError:  # running from a source tree without an install
    __version__ = "0.0.0"

__all__ = ["Mesh", "Superquadric", "generate", "load_dataset", "paper_training_set", "__version__"]
