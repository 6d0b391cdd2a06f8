"""The contact measurements of docs/world.md ("Contact parameters and measurements")."""

from __future__ import annotations

import pytest

from rfl.sim.contact_probe import press


@pytest.fixture
def world(make_cfg):
    return make_cfg().world


def test_aligned_peg_pressed_at_20N_penetrates_less_than_0_1_mm(world):
    result = press(world, force_n=20.0, lateral_force_n=2.0, start_height_m=-0.002)
    assert result.warnings == 0
    assert result.max_penetration_m < 0.1e-3


def test_aligned_peg_slides_to_the_bottom(world):
    result = press(world, force_n=20.0, lateral_force_n=2.0, start_height_m=-0.002)
    # Pressed against the wall by 2 N the whole way, it still reaches the bottom.
    assert result.tip_depth_m == pytest.approx(result.bore_depth_m, abs=0.1e-3)
    assert result.lateral_offset_m == pytest.approx(0.4e-3, abs=0.1e-3)  # touching the wall


def test_peg_2mm_off_axis_cannot_pass_through_the_fixture_at_50N(world):
    result = press(world, offset_xy_m=(0.002, 0.0), force_n=50.0, lateral_free=False)
    assert result.warnings == 0
    assert result.tip_depth_m < 0.2e-3  # it rests on the upper face
    assert result.max_penetration_m < 0.2e-3


def test_peg_on_the_bore_axis_with_no_side_load_also_reaches_the_bottom(world):
    result = press(world, force_n=20.0, start_height_m=0.002)
    assert result.tip_depth_m == pytest.approx(result.bore_depth_m, abs=0.1e-3)
