"""Contact parameters for the 0.4 mm radial clearance, in one place.

MuJoCo's soft contacts let geoms overlap by an amount set by ``solref`` (time constant and
damping ratio of the contact spring) and ``solimp`` (the impedance curve). The defaults
(solref 0.02 s) let a 20 N push sink the peg millimetres into the bore wall, which at a
0.4 mm clearance is the difference between "inserts" and "jams". The values here were
tuned and are measured by ``tests/sim/test_contact.py`` (numbers in docs/world.md):

- ``SOLREF``: 4 ms time constant (twice the 1 ms timestep, MuJoCo's stability bound is
  2 timesteps), critically damped;
- ``SOLIMP``: impedance 0.95 -> 0.99 over 1 mm of penetration: stiff contacts early;
- elliptic friction cones and ``IMPRATIO`` = 10 so that tangential friction is as stiff as
  the normal direction and a wedged peg does not creep;
- ``FRICTION``: 0.3 sliding friction for 3D-printed PLA on PLA (no torsional/rolling);
- ``CCD_ITERATIONS`` / ``CCD_TOLERANCE``: the convex (GJK/EPA) collision of the peg's rim
  with the bore sectors needs more iterations than MuJoCo's default: with the default,
  EPA occasionally stopped early where the rim crosses the seam between two sectors and
  reported a 0.7 mm overlap for one step, which kicked the peg up by 0.6 mm.
"""

from __future__ import annotations

SOLREF: tuple[float, float] = (0.004, 1.0)
SOLIMP: tuple[float, float, float] = (0.95, 0.99, 0.001)
FRICTION: tuple[float, float, float] = (0.3, 0.005, 0.0001)
IMPRATIO: float = 10.0
CONE: str = "elliptic"
MARGIN_M: float = 0.0
CCD_ITERATIONS: int = 200
CCD_TOLERANCE: float = 1e-8

# Collision bitmasks (contype / conaffinity). The peg and fixture collide with each other;
# arm links (contype 2, conaffinity 0, see assets/panda.xml) collide only with the fixture
# and the table, never with each other or the peg.
PEG_CONTYPE, PEG_CONAFFINITY = 1, 1
FIXTURE_CONTYPE, FIXTURE_CONAFFINITY = 1, 3


def configure_options(option) -> None:
    """Set the solver options of this module on an MJCF ``<option>`` element."""
    option.cone = CONE
    option.impratio = IMPRATIO
    option.integrator = "implicitfast"
    option.ccd_iterations = CCD_ITERATIONS
    option.ccd_tolerance = CCD_TOLERANCE
    option.flag.multiccd = "enable"


def contact_attributes() -> dict[str, object]:
    """Geom attributes shared by every geom of the peg and the fixture."""
    return {"solref": SOLREF, "solimp": SOLIMP, "friction": FRICTION, "margin": MARGIN_M}
