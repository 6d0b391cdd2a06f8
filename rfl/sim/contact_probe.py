"""Contact measurements of the peg in the bore, on the same peg and fixture entities.

The probe holds the peg upright on a carriage with three slide joints (no rotation: the peg
stays aligned with the bore's axis) and pushes it down with a constant force. The carriage
has the arm's apparent mass at the tcp (2 kg), a vertical damper that limits the descent to
an insertion speed (20 N / 1000 N s/m = 2 cm/s, as the insertion state moves) and, when
free sideways, a soft lateral spring (200 N/m) that stands in for a compliant impedance
controller. A sideways force can press the peg against the bore wall while it slides.
Penetration is MuJoCo's contact distance (negative when geoms overlap); the worst one over
the run is reported.

``python experiments/contact_probe.py`` prints the measurements of docs/world.md with it;
``python -m rfl.demo`` writes them to ``contact.json``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control import mjcf
from omegaconf import DictConfig

from rfl.sim import contact
from rfl.sim.hole import Hole
from rfl.sim.peg import Peg

CARRIAGE_MASS_KG = 2.0
LATERAL_STIFFNESS_N_M = 200.0
LATERAL_DAMPING_N_S_M = 40.0
VERTICAL_DAMPING_N_S_M = 1000.0


@dataclass(frozen=True)
class ProbeResult:
    """Outcome of one press.

    Attributes:
        max_penetration_m: worst contact overlap between peg and fixture over the run, m.
        tip_depth_m: final depth of the peg's tip below the fixture's upper face, m.
        bore_depth_m: depth of the bore (the bottom is at this depth), m.
        lateral_offset_m: final horizontal distance of the tip from the bore axis, m.
        warnings: total MuJoCo warnings raised during the run.
    """

    max_penetration_m: float
    tip_depth_m: float
    bore_depth_m: float
    lateral_offset_m: float
    warnings: int


def _build_probe(world: DictConfig, lateral_free: bool) -> mjcf.RootElement:
    root = mjcf.RootElement(model="contact_probe")
    root.option.timestep = world.physics_timestep_s
    contact.configure_options(root.option)
    root.option.gravity = [0, 0, -9.81]
    hole = Hole(
        diameter_m=world.hole_diameter_m,
        depth_m=world.hole_depth_m,
        half_width_m=world.fixture_half_width_m,
        base_thickness_m=world.fixture_base_thickness_m,
        n_sectors=world.bore_sectors,
    )
    root.attach(hole.mjcf_model)
    carriage = root.worldbody.add("body", name="carriage", pos=[0, 0, 0])
    carriage.add("inertial", mass=CARRIAGE_MASS_KG, pos=[0, 0, 0], diaginertia=[1e-3] * 3)
    spring = dict(stiffness=LATERAL_STIFFNESS_N_M, damping=LATERAL_DAMPING_N_S_M)
    for axis, name in (([1, 0, 0], "x"), ([0, 1, 0], "y")):
        if lateral_free:
            carriage.add("joint", name=f"slide_{name}", type="slide", axis=axis, **spring)
    carriage.add(
        "joint", name="slide_z", type="slide", axis=[0, 0, 1], damping=VERTICAL_DAMPING_N_S_M
    )
    peg = Peg(
        diameter_m=world.peg_diameter_m, length_m=world.peg_length_m, mass_kg=world.peg_mass_kg
    )
    # The peg points down: flip the flange frame so the peg's +z is world -z.
    site = carriage.add("site", name="mount", quat=[0, 1, 0, 0])
    site.attach(peg.mjcf_model)
    return root


def press(
    world: DictConfig,
    offset_xy_m: tuple[float, float] = (0.0, 0.0),
    force_n: float = 20.0,
    start_height_m: float = 0.002,
    duration_s: float = 3.0,
    lateral_free: bool = True,
    lateral_force_n: float = 0.0,
) -> ProbeResult:
    """Push the upright peg down onto/into the bore with a constant force.

    Args:
        world: the ``world`` config node.
        offset_xy_m: start offset of the peg's axis from the bore's axis, m.
        force_n: downward force on the carriage (on top of gravity), N.
        start_height_m: start height of the tip above the fixture's upper face, m.
        duration_s: simulated time, s.
        lateral_free: whether the carriage may move sideways (on a soft spring).
        lateral_force_n: sideways force along +x, N (presses the peg against the wall).
    """
    root = _build_probe(world, lateral_free)
    root.find("body", "carriage").pos = [
        offset_xy_m[0],
        offset_xy_m[1],
        world.peg_length_m + start_height_m,
    ]
    physics = mjcf.Physics.from_mjcf_model(root)
    model, data = physics.model.ptr, physics.data.ptr
    carriage_id = model.body("carriage").id
    tip_site = model.site("peg/tcp").id
    peg_geom = model.geom("peg/peg_shaft").id
    hole_geoms = {i for i in range(model.ngeom) if model.geom(i).name.startswith("hole/hole")}
    mujoco.mj_forward(model, data)
    worst = 0.0
    for _ in range(round(duration_s / model.opt.timestep)):
        data.xfrc_applied[carriage_id, 0] = lateral_force_n
        data.xfrc_applied[carriage_id, 2] = -force_n
        mujoco.mj_step(model, data)
        for c in data.contact[: data.ncon]:
            if (c.geom1 == peg_geom and c.geom2 in hole_geoms) or (
                c.geom2 == peg_geom and c.geom1 in hole_geoms
            ):
                worst = max(worst, -float(c.dist))
    tip = data.site_xpos[tip_site]
    return ProbeResult(
        max_penetration_m=worst,
        tip_depth_m=float(-tip[2]),
        bore_depth_m=float(world.hole_depth_m),
        lateral_offset_m=float(np.hypot(tip[0], tip[1])),
        warnings=int(sum(w.number for w in data.warning)),
    )
