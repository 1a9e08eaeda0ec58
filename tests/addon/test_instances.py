"""Volumes render where Blender puts them: instances, non-uniform scales, mirrors (as Cycles
renders them), and a sheared object is refused in one line."""
import numpy as np
import pytest

TOL = 1e-4


@pytest.fixture(scope="module")
def inst(blender):
    return blender.run("instance_checks.py", timeout=600)


def test_a_collection_instance_renders_at_its_matrix(inst):
    assert len(inst["collection_instances"]) == 1        # the excluded source itself renders nothing
    assert inst["collection"]["alpha"] > 0.2
    assert inst["collection"]["diff"] <= TOL


def test_geometry_node_instances_render_at_their_points(inst):
    assert inst["gn_count"] == 2
    # Each instance sits at its point, carrying the volume's own placement (Object Info, Relative).
    got = sorted(np.round(inst["gn_translations"], 4).tolist())
    want = sorted((np.array([[-0.5, 0.3, 0.0], [0.6, -0.4, 0.3]]) + inst["vol_translation"]).tolist())
    assert np.allclose(got, want, atol=1e-4)
    assert inst["gn"]["alpha"] > 0.2
    assert inst["gn"]["diff"] <= TOL


def test_a_non_uniform_scale_renders_as_that_spacing(inst):
    assert inst["stretch"]["alpha"] > 0.2
    assert inst["stretch"]["diff"] <= TOL


def test_a_mirrored_object_renders_as_the_flipped_volume(inst):
    assert inst["mirror"]["alpha"] > 0.2
    assert inst["mirror"]["diff"] <= TOL


def test_a_sheared_object_is_one_error(inst):
    err = inst["sheared_error"]
    assert isinstance(err, str) and "sheared" in err and "\n" not in err
