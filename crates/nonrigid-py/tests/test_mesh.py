"""Mesh construction, dtype and order conversion, errors, pickling."""

import pickle

import numpy as np
import pytest

import nonrigid
from conftest import torus


def test_arrays_round_trip_exactly(small_torus):
    v, f = small_torus
    m = nonrigid.Mesh(v, f)
    assert m.n_vertices == len(v) and m.n_faces == len(f)
    assert m.vertices.dtype == np.float64 and m.vertices.shape == (len(v), 3)
    assert m.faces.dtype == np.int64 and m.faces.shape == (len(f), 3)
    np.testing.assert_array_equal(m.vertices, v)
    np.testing.assert_array_equal(m.faces, f)


@pytest.mark.parametrize(
    "convert",
    [
        lambda v, f: (v.astype(np.float32).astype(np.float64), f),  # exact float32 values below
        lambda v, f: (np.asfortranarray(v), np.asfortranarray(f)),
        lambda v, f: (v.astype(">f8"), f.astype(">i4")),
        lambda v, f: (v, f.astype(np.int32)),
        lambda v, f: (v, f.astype(np.uint16)),
        lambda v, f: (v, f.astype(np.uint64)),
        lambda v, f: (v, f.astype(np.float64)),
        lambda v, f: (np.repeat(v, 2, axis=0)[::2], f),  # a strided view
        lambda v, f: (v.tolist(), f.tolist()),
    ],
)
def test_any_dtype_and_order_gives_the_same_mesh(small_torus, convert):
    v, f = small_torus
    v = v.astype(np.float32).astype(np.float64)  # values exactly representable in float32
    reference = nonrigid.Mesh(v, f)
    assert nonrigid.Mesh(*convert(v, f)) == reference
    assert nonrigid.Mesh(v.astype(np.float32), f) == reference


def test_float32_input_is_widened_not_rounded_twice():
    v = np.array([[0.1, 0.2, 0.3], [1, 0, 0], [0, 1, 0]], dtype=np.float32)
    m = nonrigid.Mesh(v, [[0, 1, 2]])
    np.testing.assert_array_equal(m.vertices, v.astype(np.float64))


def test_face_index_out_of_range_names_the_face(small_torus):
    v, f = small_torus
    f = f.copy()
    f[7, 1] = len(v)
    with pytest.raises(nonrigid.MeshError, match=r"face 7 refers to vertex %d" % len(v)):
        nonrigid.Mesh(v, f)
    f[7, 1] = -1
    with pytest.raises(nonrigid.MeshError, match=r"face 7 .*negative"):
        nonrigid.Mesh(v, f)
    with pytest.raises(nonrigid.MeshError, match="out of range|only"):
        nonrigid.Mesh(v, np.full((1, 3), 2**63 + 5, dtype=np.uint64))


def test_one_based_faces_get_a_hint():
    v = np.eye(3)
    with pytest.raises(nonrigid.MeshError, match="1-based"):
        nonrigid.Mesh(v, [[1, 2, 3]])


def test_nan_coordinate_is_an_error_naming_the_vertex(small_torus):
    v, f = small_torus
    v = v.copy()
    v[5, 2] = np.nan
    with pytest.raises(nonrigid.MeshError, match="vertex 5 has a non-finite"):
        nonrigid.Mesh(v, f)
    with pytest.raises(nonrigid.MeshError, match="vertex 5"):
        nonrigid.eigs(v, f, 10)


def test_bad_shapes_and_dtypes_are_value_errors(small_torus):
    v, f = small_torus
    with pytest.raises(ValueError, match="n x 3"):
        nonrigid.Mesh(v[:, :2], f)
    with pytest.raises(ValueError, match="m x 3"):
        nonrigid.Mesh(v, f.ravel())
    with pytest.raises(nonrigid.MeshError, match="non-integral"):
        nonrigid.Mesh(v, f + 0.5)
    with pytest.raises(ValueError, match="integer"):
        nonrigid.Mesh(v, f.astype(bool))
    with pytest.raises(ValueError, match="real numeric"):
        nonrigid.Mesh(v.astype(complex), f)


def test_load_reads_the_file_as_is(tmp_path, small_torus):
    v, f = small_torus
    path = tmp_path / "t.off"
    nonrigid.Mesh(v, f).save(path)
    m = nonrigid.load(path)
    assert m.source == str(path)
    np.testing.assert_array_equal(m.faces, f)
    np.testing.assert_allclose(m.vertices, v, rtol=1e-15, atol=0)


def test_bad_file_is_a_mesh_error_with_path_and_line(tmp_path):
    path = tmp_path / "bad.off"
    path.write_text("OFF\n3 1 0\n0 0 0\n1 0 zero\n0 1 0\n3 0 1 2\n")
    with pytest.raises(nonrigid.MeshError) as err:
        nonrigid.load(path)
    assert err.value.path == str(path)
    assert err.value.line == 4
    assert "bad.off:4" in str(err.value)
    with pytest.raises(FileNotFoundError) as missing:
        nonrigid.load(tmp_path / "nope.off")
    assert missing.value.filename == str(tmp_path / "nope.off")


def test_info_is_the_mesh_info_report(small_torus):
    v, f = small_torus
    info = nonrigid.Mesh(v, f).info()
    assert info["vertices"] == len(v) and info["faces"] == len(f)
    assert info["watertight"] is True and info["genus"] == 1
    assert info["euler_characteristic"] == 0 and info["file"] is None
    # Not repaired: a duplicated face is kept and reported.
    g = np.vstack([f, f[:1]])
    info = nonrigid.Mesh(v, g).info()
    assert info["faces"] == len(f) + 1 and info["duplicate_faces"] == 1


def test_mesh_pickles(tmp_path, small_torus):
    v, f = small_torus
    m = nonrigid.Mesh(v, f)
    back = pickle.loads(pickle.dumps(m))
    assert back == m and back.content_hash() == m.content_hash()
    path = tmp_path / "t.ply"
    m.save(path)
    loaded = nonrigid.load(path)
    again = pickle.loads(pickle.dumps(loaded))
    assert again == loaded and again.source == str(path)


def test_different_meshes_differ():
    a = nonrigid.Mesh(*torus(seed=1))
    b = nonrigid.Mesh(*torus(seed=2))
    assert a != b and a.content_hash() != b.content_hash()
