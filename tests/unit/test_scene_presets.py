"""A scene's own presets ([scene.<scene>.<preset>] in a fidelity file) replace only the
knobs they give, apply only to that scene, and are checked like the general ones."""

import pytest

from dem_orch.cli import main
from dem_orch.errors import InputError
from dem_orch.fidelity import load_preset, load_presets, preset_notes, scene_overrides
from dem_orch.paths import CASES
from dem_orch.scenes import available

GENERAL = """
[preset.fast]
note = "general"
size_scale = 2.0
shear_modulus = 1.0e7
dt_fraction = 0.3
dump_interval = 0.05
mesh_size = 0.02
"""


def _file(tmp_path, text):
    path = tmp_path / "fidelity.toml"
    # a top-level key must come before the first table
    path.write_text(text + GENERAL if not text.startswith("[") else GENERAL + text)
    return path


def test_an_override_replaces_only_the_knobs_it_gives(tmp_path):
    path = _file(tmp_path, "[scene.funnel.fast]\nsize_scale = 1.3\n")
    own = load_presets(path, scene="funnel")["fast"]
    general = load_presets(path)["fast"]
    assert (own.size_scale, general.size_scale) == (1.3, 2.0)
    assert own.replace(size_scale=2.0) == general
    assert load_presets(path, scene="other")["fast"] == general
    # no note of its own: the general preset's
    assert preset_notes(path, scene="funnel")["fast"] == "general"


@pytest.mark.parametrize("text, words", [
    ("[scene.funnel.slow]\nsize_scale = 1.3\n", "[scene.funnel] has unknown section slow; "
                                                 "allowed: fast"),
    ("[scene.funnel.fast]\nthreads = 2\n", "[scene.funnel.fast] has unknown key threads"),
    ("[scene.funnel.fast]\nsize_scale = \"1.3\"\n",
     "[scene.funnel.fast] size_scale = '1.3' is not a number"),
    ("[scene.funnel.fast]\nsize_scale = 9.0\n", "size_scale = 9.0 is out of range"),
    ("[scene.funnel.fast]\nnote = 1\n", "[scene.funnel.fast] note = 1 is not text"),
    ("[scene]\nfunnel = 3\n", "[scene.funnel] must be a table"),
    ("scene = 3\n", "[scene] must be a table"),
])
def test_a_bad_override_is_refused_in_one_line(tmp_path, text, words):
    path = _file(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_presets(path, scene="funnel")
    assert words in str(info.value)
    assert str(path) in str(info.value)
    assert "\n" not in str(info.value)


def test_every_shipped_override_names_a_shipped_scene():
    assert set(scene_overrides()) <= set(available())


def test_the_full_funnel_presets_pass_its_outlet_and_the_general_default_does_not():
    """The V-funnel's 65 mm outlet takes at most ×1.3 (five largest grains across)."""
    from dem_orch.mixes import load_psd
    from dem_orch.scenes import load_scene
    scene = load_scene("vfunnel")
    real = load_psd().d_max
    for name, fid in load_presets(scene="vfunnel").items():
        if name == "test":      # the small test scenes' preset; vfunnel_small takes it
            continue
        assert scene.outlet_side / (fid.size_scale * real) >= scene.min_outlet_ratio - 1e-9, name
    assert scene.outlet_side / (load_preset("default").size_scale * real) < 5


def test_the_cli_takes_the_scenes_preset_by_name_or_file(capsys):
    from dem_orch.cli import _fidelity
    path = str(CASES / "scenes" / "vfunnel.toml")
    assert _fidelity("default", {}, "vfunnel").size_scale == 1.3
    assert _fidelity("default", {}, path).shear_modulus == 2e7
    assert _fidelity("default", {"size_scale": 1.1}, "vfunnel").size_scale == 1.1
    assert _fidelity("default", {}, "slump").size_scale == 2.0
    main(["list"])
    out = capsys.readouterr().out
    assert "presets of scene vfunnel (where they differ):" in out
    assert "size ×1.3, G 2e+07 Pa" in out
