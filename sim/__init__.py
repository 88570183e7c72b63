"""The simulated household world: PyBullet scenes, soft garments, light, camera, and dataset generation.

Importing ``sim`` itself is cheap; pybullet is loaded by the modules that step or render.
"""
