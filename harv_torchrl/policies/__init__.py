"""The policy layer, below both :mod:`harv_torchrl.controllers` and :mod:`harv_torchrl.training`:
the actor-critic networks and the net config's schema (:mod:`.networks`), the project's
checkpoint files (:mod:`.checkpoint`: atomic writes, data-only loads, ``CheckpointError``) and a
policy's own file, ``policy.pt``, written and read back (:mod:`.policy_io`).

A trained policy is loaded from here by the RL controller and by ``harv export``; training
builds its networks and writes its files with the same modules.
"""
