"""Trainers that live beside the library, not in it (as VGGT keeps ``training/`` beside ``vggt/``).

- :mod:`training.vggt`: fine-tune or train VGGT on LeRobot datasets (``python -m training.vggt.train``).
"""
