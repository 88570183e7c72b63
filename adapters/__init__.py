"""Sim-to-real adaptation of a trained perception model (the paper's Supplementary Sec. 4).

``fda`` (Fourier domain adaptation), ``entropy`` (entropy minimisation), ``pseudo``
(class-wise confident pseudo-labels), ``target`` (folders of plain target images),
``export`` (a dataset split as such a folder) and ``train`` (the three-stage command).
Torch only: nothing here imports pybullet or zmq.
"""
