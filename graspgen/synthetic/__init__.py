"""Built-in synthetic data: a stand-in for GRAB/AMASS in demos and tests (docs/synthetic.md).

The procedural body (:class:`graspgen.body.procedural.ProceduralBody`) performs pretraining
motions, grasps procedural objects (found by optimisation) and approaches them; everything is
written with the real cache writers, so every DataModule reads it unchanged.
"""

from graspgen.synthetic.builder import (
    SIZES,
    build_objects,
    build_synthetic,
    object_split,
    subject_split,
)
from graspgen.synthetic.objects import (
    OBJECT_KINDS,
    SyntheticObject,
    make_object,
    marching_tetrahedra,
)

__all__ = [
    "OBJECT_KINDS",
    "SIZES",
    "SyntheticObject",
    "build_objects",
    "build_synthetic",
    "make_object",
    "marching_tetrahedra",
    "object_split",
    "subject_split",
]
