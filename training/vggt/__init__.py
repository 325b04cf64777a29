"""VGGT training: multi-view frames from LeRobot datasets (:mod:`.data`), the official losses (:mod:`.losses`)
and the trainer with exact resume and export (:mod:`.train`)."""
