"""The hole fixture: a square plate with a 25.8 mm bore made of convex annular sectors.

Frame: the fixture's body frame sits at the centre of the bore's upper face, z up. Tilting
the body therefore pivots about that point (paper §V-A), and the peg's tip, resting there,
still falls between the hole's edges.

The bore wall is ``bore_sectors`` convex prisms. Sector k spans the angles
[theta_k, theta_k+1], theta_k = pi/4 + 2 pi k / n; each is the convex hull of the inner
chord (on a circle whose chords are tangent to the bore circle, so the bore's inscribed
diameter is exactly ``hole_diameter_m``) and the matching piece of the plate's square
outline. The square's corners fall on sector boundaries, so every sector is convex and the
sectors tile the plate without gaps. A box closes the bore at the bottom.
"""

from __future__ import annotations

import math

import numpy as np
from dm_control import composer, mjcf

from rfl.sim import contact


def sector_vertices(
    inner_radius_m: float, half_width_m: float, depth_m: float, n_sectors: int, k: int
) -> np.ndarray:
    """Vertices of bore sector ``k``, shape (8, 3), in m, in the fixture frame.

    Args:
        inner_radius_m: radius of the bore's inscribed circle.
        half_width_m: half the side of the plate's square outline.
        depth_m: bore depth; the sector spans z in [-depth_m, 0].
        n_sectors: number of sectors, a multiple of 4.
        k: sector index in [0, n_sectors).
    """
    half_angle = math.pi / n_sectors
    vertex_radius = inner_radius_m / math.cos(half_angle)
    points = []
    for theta in (math.pi / 4 + 2 * half_angle * k, math.pi / 4 + 2 * half_angle * (k + 1)):
        c, s = math.cos(theta), math.sin(theta)
        inner = (vertex_radius * c, vertex_radius * s)
        reach = half_width_m / max(abs(c), abs(s))
        outer = (reach * c, reach * s)
        points.extend([inner, outer])
    return np.array([(x, y, z) for z in (0.0, -depth_m) for x, y in points])


class Hole(composer.Entity):
    """The fixture with the bore; every geom's name starts with ``hole``.

    Args:
        diameter_m: inscribed bore diameter (paper: 0.0258 m).
        depth_m: bore depth (not in the paper; config ``world.hole_depth_m``).
        half_width_m: half the side of the square top plate.
        base_thickness_m: thickness of the bottom plate below the bore.
        n_sectors: number of convex sectors of the bore wall (multiple of 4).
    """

    def _build(
        self,
        diameter_m: float = 0.0258,
        depth_m: float = 0.040,
        half_width_m: float = 0.10,
        base_thickness_m: float = 0.010,
        n_sectors: int = 24,
    ):
        self._diameter_m = diameter_m
        self._depth_m = depth_m
        self._half_width_m = half_width_m
        self._mjcf_root = mjcf.RootElement(model="hole")
        self._body = self._mjcf_root.worldbody.add("body", name="fixture")
        attrs = dict(
            contype=contact.FIXTURE_CONTYPE,
            conaffinity=contact.FIXTURE_CONAFFINITY,
            rgba=[0.35, 0.45, 0.6, 1],
            condim=4,
            **contact.contact_attributes(),
        )
        self._sectors = []
        for k in range(n_sectors):
            verts = sector_vertices(diameter_m / 2, half_width_m, depth_m, n_sectors, k)
            mesh = self._mjcf_root.asset.add(
                "mesh", name=f"hole_sector_{k}", vertex=verts.ravel().tolist()
            )
            self._sectors.append(
                self._body.add("geom", name=f"hole_sector_{k}", type="mesh", mesh=mesh, **attrs)
            )
        self._bottom = self._body.add(
            "geom",
            name="hole_bottom",
            type="box",
            size=[half_width_m, half_width_m, base_thickness_m / 2],
            pos=[0, 0, -depth_m - base_thickness_m / 2],
            **attrs,
        )
        self._goal = self._body.add(
            "site", name="goal", pos=[0, 0, -depth_m], size=[0.003], rgba=[0, 1, 0, 1], group=4
        )
        self._entry = self._body.add("site", name="entry", size=[0.003], rgba=[1, 1, 0, 1], group=4)

    @property
    def mjcf_model(self):
        return self._mjcf_root

    @property
    def body(self):
        """The fixture body; its pose is the hole pose (frame at the bore's upper face)."""
        return self._body

    @property
    def goal_site(self):
        """The goal point: centre of the bore's lower side (paper §V-A)."""
        return self._goal

    @property
    def entry_site(self):
        """Centre of the bore's upper face: the pivot of the orientation uncertainty."""
        return self._entry

    @property
    def sector_geoms(self):
        return tuple(self._sectors)

    @property
    def bottom_geom(self):
        return self._bottom

    @property
    def diameter_m(self) -> float:
        return self._diameter_m

    @property
    def depth_m(self) -> float:
        return self._depth_m

    @property
    def half_width_m(self) -> float:
        """Half the side of the square top plate, m."""
        return self._half_width_m
