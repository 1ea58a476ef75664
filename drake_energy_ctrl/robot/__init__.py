"""Layer 1: the iiwa 7 R800 and what is computed from it alone.

- ``model``: the shipped SDF, the controller plant, the tool on the flange, joint limits;
- ``kinematics``: one kinematics pass per tick (poses, Jacobians, M, C v, gravity), compiled;
- ``body_geometry``: the links' collision capsules read from the model's SceneGraph.
"""
