"""The physics of a granular gas of viscoelastic grains: pure numbers of the theory, restitution
laws, collision moments and time scales (docs/theory.md).
"""
