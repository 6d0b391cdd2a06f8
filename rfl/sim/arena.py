"""The arena: floor, a table under the fixture, lights, and an overview camera."""

from __future__ import annotations

import numpy as np
from dm_control import composer

from rfl.sim import contact
from rfl.sim.geometry import look_at_xyaxes


class Arena(composer.Arena):
    """Floor at z = 0, a table whose top is at ``table_height_m``, an overview camera.

    Args:
        table_height_m: height of the table top (the fixture stands on it), in m.
        table_center_xy_m: (x, y) of the table's centre in the world frame, in m.
    """

    def _build(
        self,
        table_height_m: float = 0.05,
        table_center_xy_m: tuple[float, float] = (0.5, 0.0),
        name: str = "arena",
    ):
        super()._build(name=name)
        root = self._mjcf_root
        root.visual.headlight.ambient = [0.4, 0.4, 0.4]
        root.visual.headlight.diffuse = [0.6, 0.6, 0.6]
        getattr(root.visual, "global").offwidth = 640
        getattr(root.visual, "global").offheight = 480
        root.visual.quality.shadowsize = 0
        grid = root.asset.add(
            "texture",
            name="grid",
            type="2d",
            builtin="checker",
            width=256,
            height=256,
            rgb1=[0.82, 0.82, 0.8],
            rgb2=[0.72, 0.72, 0.7],
        )
        floor_mat = root.asset.add("material", name="floor", texture=grid, texrepeat=[8, 8])
        self._floor = root.worldbody.add(
            "geom",
            name="floor",
            type="plane",
            size=[2, 2, 0.1],
            material=floor_mat,
            contype=contact.FIXTURE_CONTYPE,
            conaffinity=contact.FIXTURE_CONAFFINITY,
        )
        half_height = table_height_m / 2
        self._table = root.worldbody.add(
            "geom",
            name="table",
            type="box",
            size=[0.25, 0.3, half_height],
            pos=[table_center_xy_m[0], table_center_xy_m[1], half_height],
            rgba=[0.55, 0.42, 0.3, 1],
            contype=contact.FIXTURE_CONTYPE,
            conaffinity=contact.FIXTURE_CONAFFINITY,
        )
        root.worldbody.add(
            "light", name="key", pos=[0.8, -0.6, 1.8], dir=[-0.3, 0.3, -1], castshadow=False
        )
        overview_pos = np.array([1.2, -0.85, 0.75])
        self._overview = root.worldbody.add(
            "camera",
            name="overview",
            pos=overview_pos,
            fovy=45,
            xyaxes=look_at_xyaxes(overview_pos, np.array([0.35, 0.0, 0.25])),
        )

    @property
    def overview_camera(self):
        return self._overview
