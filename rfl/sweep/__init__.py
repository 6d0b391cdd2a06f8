"""Seed sweeps: bookkeeping and launchers (local processes, Slurm via submitit).

``python -m rfl.run -m ...`` uses ``hydra/launcher=rfl_local`` by default; on a cluster,
``hydra/launcher=rfl_submitit_slurm``. See docs/cluster.md.
"""
