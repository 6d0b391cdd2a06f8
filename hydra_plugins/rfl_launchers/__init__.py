"""rfl's Hydra launchers (Hydra loads launcher classes only from the ``hydra_plugins`` package).

The implementations live in :mod:`rfl.sweep`; this package names them for Hydra and
registers their configs: ``hydra/launcher=rfl_local`` (the default of ``rfl.run -m``),
``rfl_submitit_local`` and ``rfl_submitit_slurm``.
"""
