"""Scene: the paper's defaults, validation with one-line messages, TOML layout."""
import math

import pytest

from clogmodel import Scene, SceneError, Silo, Species, pair_key
from clogmodel.scenefile import apply_overrides, build, load_scene_file
from clogmodel.scene import scene_from_dict


def test_defaults_are_the_papers_setup():
    s = Scene()
    assert s.silo.width == 0.40 and s.silo.gap == 6.12e-3 and s.silo.orifice == 11e-3
    assert s.soft.diameter == s.hard.diameter == 6e-3
    assert s.soft.youngs_modulus == 1e5 and s.hard.youngs_modulus == 5e7
    assert s.pair("hyd", "hyd").friction == 0.02 and s.pair("hyd", "hyd").restitution == 0.5
    assert s.pair("hf", "hf").friction == 0.6 and s.pair("hf", "hf").restitution == 0.8
    assert s.pair("hf", "hyd").friction == s.pair("hyd", "hf").friction == 0.2
    # walls: the grain's own friction; hydrogel on the bottom plate = mu_hyd-hf
    assert s.walls["hyd"].friction == 0.02 and s.walls["hyd"].bottom_friction == 0.2
    assert s.walls["hf"].friction == 0.6
    assert s.x_hf == 0.10 and s.grains == 10_000
    # rho0*phi*gap ~ 3.7 kg/m^2 and ~10,000 grains fill the 80 cm cell
    assert s.areal_density == pytest.approx(3.7, rel=0.02)
    assert 0.7 < s.initial_fill_height < 0.8
    assert s.soft.mass == pytest.approx(math.pi / 6 * 0.006 ** 3 * 1020)


@pytest.mark.parametrize("change, needle", [
    (dict(silo=dict(width=-0.1)), "silo.width = -0.1"),
    (dict(silo=dict(orifice=0.0)), "silo.orifice = 0.0"),
    (dict(mixture=dict(x_hf=1.5)), "mixture.x_hf = 1.5: must be in [0, 1]"),
    (dict(mixture=dict(x_hf="a lot")), "mixture.x_hf = 'a lot': must be a number"),
    (dict(species=dict(hyd=dict(diameter=-1))), "species.hyd.diameter = -1"),
    (dict(pairs={"hyd-hf": dict(restitution=0)}), "pairs.hf-hyd.restitution = 0"),
    (dict(fill=dict(grains=0)), "fill.grains = 0"),
    (dict(silo=dict(colour=1)), "silo.colour: unknown key"),
    (dict(mixtures=dict()), "mixtures: unknown section"),
])
def test_bad_values_name_the_field(change, needle):
    with pytest.raises(SceneError) as e:
        scene_from_dict(change)
    assert needle in str(e.value)
    assert "\n" not in str(e.value)


def test_dict_round_trip_and_pair_keys():
    s = Scene(silo=Silo(orifice=0.012), x_hf=0.05, grains=1234)
    assert scene_from_dict(s.to_dict()) == s
    assert pair_key("hyd", "hf") == pair_key("hf", "hyd")


def test_fill_by_height():
    s = scene_from_dict({"fill": {"height": 0.4}})
    assert s.initial_fill_height == pytest.approx(0.4, abs=s.height_per_grain)


def test_species_order_soft_first():
    with pytest.raises(SceneError, match="first species must be soft"):
        Scene(species=(Species("a", 6e-3, 1000, 1e6, 0.3, False),
                       Species("b", 6e-3, 1000, 1e6, 0.3, True)))


def test_overrides_and_example_file(tmp_path):
    d = apply_overrides({}, ["silo.orifice=0.012", "release.flush_wait=inf",
                             "pairs.hyd-hf.friction=0.05", "pressure.model=hydrostatic"])
    scene, params = build(d)
    assert scene.silo.orifice == 0.012 and scene.pair("hyd", "hf").friction == 0.05
    assert math.isinf(params.release.flush_wait) and params.pressure.model == "hydrostatic"
    import pathlib
    ex = pathlib.Path(__file__).parents[1] / "examples" / "scene.toml"
    scene, params = load_scene_file(ex)
    assert scene == Scene()
    with pytest.raises(SceneError, match="no such file"):
        load_scene_file(tmp_path / "missing.toml")
