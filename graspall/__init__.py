"""GraspALL: illumination-adaptive garment perception and grasping (the project's brain).

This package never imports pybullet or zmq; ``sim`` and ``real`` implement the
interfaces it defines.
"""

DEFAULT_CHECKPOINT = "checkpoints/graspall.pt"  # the shipped GraspALL model (python -m graspall.train), repo-relative
