"""The launcher classes Hydra instantiates, and their ConfigStore entries.

Hydra accepts plugin classes defined in the ``hydra_plugins`` package only, so each class
here is a named subclass of its implementation in :mod:`rfl.sweep`.
"""

from __future__ import annotations

from hydra.core.config_store import ConfigStore

from rfl.sweep import local, slurm


class RflLocalLauncher(local.RflLocalLauncher):
    """``hydra/launcher=rfl_local``: see :mod:`rfl.sweep.local`."""


class RflSlurmLauncher(slurm.RflSlurmLauncher):
    """``hydra/launcher=rfl_submitit_slurm``: see :mod:`rfl.sweep.slurm`."""


class RflSubmititLocalLauncher(slurm.RflSubmititLocalLauncher):
    """``hydra/launcher=rfl_submitit_local``: see :mod:`rfl.sweep.slurm`."""


_store = ConfigStore.instance()
_store.store(
    group="hydra/launcher", name="rfl_local", node=local.RflLocalLauncherConf, provider="rfl"
)
_store.store(
    group="hydra/launcher", name="rfl_submitit_slurm", node=slurm.RflSlurmConf, provider="rfl"
)
_store.store(
    group="hydra/launcher",
    name="rfl_submitit_local",
    node=slurm.RflSubmititLocalConf,
    provider="rfl",
)
