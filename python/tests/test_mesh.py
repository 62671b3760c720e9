"""treekit::mesh from Python: Mesh and its NumPy views, tubes, leaves, mesh files."""

import gc
import json
import struct

import numpy as np
import pytest

import treekit
from conftest import run_cli


def unit_cube():
    positions = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], np.float32)
    triangles = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                          [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], np.uint32)
    return positions, triangles


def glb_json(path):
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    chunk_length, chunk_type = struct.unpack_from("<I4s", data, 12)
    assert chunk_type == b"JSON"
    return json.loads(data[20:20 + chunk_length])


# ---- Mesh -----------------------------------------------------------------------------------------

def test_mesh_from_arrays_gives_them_back():
    positions, triangles = unit_cube()
    normals = positions - 0.5
    uvs = positions[:, :2].copy()
    mesh = treekit.Mesh(positions, triangles, normals=normals, uvs=uvs)
    assert (mesh.vertex_count, mesh.triangle_count) == (8, 12)
    np.testing.assert_array_equal(mesh.positions, positions)
    np.testing.assert_array_equal(mesh.triangles, triangles)
    np.testing.assert_array_equal(mesh.normals, normals)
    np.testing.assert_array_equal(mesh.uvs, uvs)
    assert mesh.positions.dtype == np.float32 and mesh.triangles.dtype == np.uint32
    assert mesh.uvs.shape == (8, 2)
    assert treekit.Mesh(positions, triangles).normals is None
    assert treekit.Mesh(positions, triangles).uvs is None
    # Non-contiguous input is read through its strides.
    wide = np.zeros((8, 6), np.float32)
    wide[:, ::2] = positions
    assert treekit.Mesh(wide[:, ::2], triangles) == treekit.Mesh(positions, triangles)
    assert mesh != treekit.Mesh(positions, triangles)


def test_mesh_arrays_are_views_of_the_mesh():
    positions, triangles = unit_cube()
    mesh = treekit.Mesh(positions, triangles, normals=positions)
    p, t, n = mesh.positions, mesh.triangles, mesh.normals
    assert p.base is mesh and t.base is mesh and n.base is mesh  # the array holds the C++ mesh
    assert np.shares_memory(p, mesh.positions)
    assert not np.shares_memory(p, positions)  # the constructor copied its input
    assert not p.flags.writeable and not t.flags.writeable
    with pytest.raises(ValueError):
        p[0, 0] = 2.0
    del mesh
    gc.collect()
    np.testing.assert_array_equal(p, positions)  # still alive through the view
    np.testing.assert_array_equal(t, triangles)


@pytest.mark.parametrize("positions, triangles, message", [
    (np.zeros((8, 3)), None, r"positions: expected a NumPy float32 array of shape \(N, 3\), got float64 array of "
                             r"shape \(8, 3\) \(convert with .astype\(numpy.float32\)\)"),
    (np.zeros((8, 2), np.float32), None, r"positions: .* got float32 array of shape \(8, 2\)$"),
    ([[0.0, 0.0, 0.0]], None, r"positions: .* got list"),
    (None, np.zeros((12, 3), np.int64), r"triangles: expected a NumPy uint32 array of shape \(N, 3\), got int64"),
    (None, np.array([[0, 1, 8]], np.uint32), r"triangles: row 0 indexes vertex 8, past the 8 positions"),
    (np.full((8, 3), np.nan, np.float32), None, r"positions: row 0 holds a number that is not finite"),
])
def test_mesh_inputs_are_checked(positions, triangles, message):
    good_p, good_t = unit_cube()
    with pytest.raises(ValueError, match=message):
        treekit.Mesh(good_p if positions is None else positions, good_t if triangles is None else triangles)


def test_normals_and_uvs_must_match_the_positions():
    p, t = unit_cube()
    with pytest.raises(ValueError, match=r"normals: 7 rows for 8 positions"):
        treekit.Mesh(p, t, normals=p[:7])
    with pytest.raises(ValueError, match=r"uvs: expected a NumPy float32 array of shape \(N, 2\)"):
        treekit.Mesh(p, t, uvs=p)


def test_vertex_normals_of_a_cube_point_outward():
    mesh = treekit.Mesh(*unit_cube())
    n = mesh.vertex_normals()
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-5)
    assert np.all(np.sum(n * (mesh.positions - 0.5), axis=1) > 0)


# ---- tubes ---------------------------------------------------------------------------------------

def test_tubes_match_treekit_mesh(tmp_path, small_tree, small_tree_file, small_tubes):
    out = tmp_path / "cli.ply"
    printed = run_cli("mesh", small_tree_file, "-o", out, "--leaves", "none")
    mesh = small_tubes.mesh
    assert f"{mesh.triangle_count} bark triangles in {len(small_tubes.pieces)} closed pieces" in printed
    cli = treekit.read_mesh(out)
    np.testing.assert_array_equal(cli.positions, mesh.positions)
    np.testing.assert_array_equal(cli.triangles, mesh.triangles)

    n_v, n_t = mesh.vertex_count, mesh.triangle_count
    assert small_tubes.triangle_branch.shape == (n_t,) and small_tubes.vertex_branch.shape == (n_v,)
    assert small_tubes.triangle_branch.max() < small_tree.branch_count
    assert np.all((small_tubes.vertex_u >= 0) & (small_tubes.vertex_u <= 1))
    assert mesh.normals.shape == (n_v, 3) and mesh.uvs.shape == (n_v, 2)
    # Every vertex lies near its own branch (within its radius plus the tolerance).
    for b in (0, small_tree.branch_count // 2, small_tree.branch_count - 1):
        cvs = small_tree.branch(b).cvs
        verts = mesh.positions[small_tubes.vertex_branch == b]
        d = np.linalg.norm(verts[:, None, :] - cvs[None, :, :3], axis=2).min(axis=1)
        seg = np.linalg.norm(np.diff(cvs[:, :3], axis=0), axis=1).max()
        assert np.all(d <= cvs[:, 3].max() * 1.2 + seg + 0.01)
    total = sum(p.triangle_count for p in small_tubes.pieces)
    assert total == n_t
    assert np.shares_memory(small_tubes.mesh.positions, small_tubes.mesh.positions)
    assert small_tubes.bark_color == small_tree.style.bark_color


def test_tube_options(small_tree, small_tubes):
    coarse = treekit.tubes(small_tree, tolerance=0.01)
    assert coarse.mesh.triangle_count < small_tubes.mesh.triangle_count
    trunk_only = treekit.tubes(small_tree, max_level=0)
    levels = np.array([b.level for b in small_tree.branches])
    assert set(levels[trunk_only.triangle_branch].tolist()) == {0}
    # Grown branches taper to a point; a blunt log shows the tip caps.
    log = treekit.Tree.from_json('{"format":"treekit-tree","version":1,'
                                 '"branches":[{"id":0,"cvs":[[0,0,0,0.3],[0,0,4,0.2]]}]}')
    np.testing.assert_allclose(treekit.tubes(log).mesh.positions[:, 2].max(), 4.2, rtol=1e-5)  # a hemisphere
    np.testing.assert_allclose(treekit.tubes(log, tip="flat").mesh.positions[:, 2].max(), 4.0, rtol=1e-6)
    overlap = treekit.tubes(small_tree, junctions="overlap")
    assert len(overlap.pieces) >= len(small_tubes.pieces)
    with pytest.raises(treekit.InvalidParameter, match=r"tubes: tolerance: value 0 is outside \[0.0001, 1000\]"):
        treekit.tubes(small_tree, tolerance=0)
    with pytest.raises(treekit.InvalidParameter, match="junctions"):
        treekit.tubes(small_tree, junctions="weld")


# ---- leaves --------------------------------------------------------------------------------------

def test_leaves(small_tree):
    leaves = treekit.leaves(small_tree)
    assert leaves.count == small_tree.leaf_count
    np.testing.assert_array_equal(leaves.leaf, np.arange(leaves.count))
    assert leaves.positions.shape == (leaves.count, 3)
    np.testing.assert_allclose(np.linalg.norm(leaves.rotations, axis=1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(leaves.scales, small_tree.leaves["scale"])
    # Strided views of the instance records (36 bytes each), no copy.
    assert leaves.positions.base is leaves and leaves.rotations.base is leaves
    assert leaves.positions.strides == (36, 4) and leaves.scales.strides == (36,)
    lo, hi = (np.array(c) for c in small_tree.bounds())
    assert np.all(leaves.positions >= lo - 1e-3) and np.all(leaves.positions <= hi + 1e-3)
    merged = leaves.mesh()
    assert merged.triangle_count == leaves.count * leaves.prototype.triangle_count
    quad = treekit.leaves(small_tree, shape="quad")
    assert quad.prototype.triangle_count == 2
    mine = treekit.Mesh(np.array([[0, 0, 0], [0.3, 0, 0.5], [0, 0, 1]], np.float32), np.array([[0, 1, 2]], np.uint32))
    assert treekit.leaves(small_tree, shape=mine).prototype.triangle_count == 1
    assert treekit.leaves(small_tree, max_level=0).count == 0


# ---- files ---------------------------------------------------------------------------------------

def test_glb_and_obj_are_the_command_lines_bytes(tmp_path, small_tree, small_tree_file, small_tubes):
    (tmp_path / "cli").mkdir()
    (tmp_path / "py").mkdir()
    leaves = treekit.leaves(small_tree)
    for name in ("tree.glb", "tree.obj"):
        run_cli("mesh", small_tree_file, "-o", tmp_path / "cli" / name)
        # The mesh command rounds OBJ numbers to a tenth of its tolerance (2 mm by default).
        treekit.write_mesh(tmp_path / "py" / name, small_tubes, leaves, obj_precision=2e-4)
    for name in ("tree.glb", "tree.obj", "tree.mtl"):
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name

    # By default the leaves are merged in the default scene and instanced in a second one.
    gltf = glb_json(tmp_path / "py" / "tree.glb")
    assert "EXT_mesh_gpu_instancing" in gltf["extensionsUsed"]
    assert "extensionsRequired" not in gltf
    assert {m["name"] for m in gltf["meshes"]} == {"bark", "leaves"}
    assert [s["name"] for s in gltf["scenes"]] == ["leaves merged", "leaves instanced"] and gltf["scene"] == 0
    default_nodes = [gltf["nodes"][n] for n in gltf["scenes"][0]["nodes"]]
    assert not any("extensions" in n for n in default_nodes)
    treekit.write_mesh(tmp_path / "instanced.glb", small_tubes, treekit.leaves(small_tree, glb="instanced"))
    assert len(glb_json(tmp_path / "instanced.glb")["scenes"]) == 1
    with pytest.raises(treekit.InvalidParameter, match="leaves: 'all'"):
        treekit.leaves(small_tree, glb="all")

    treekit.write_mesh(tmp_path / "merged.glb", small_tubes, treekit.leaves(small_tree, merged=True))
    assert "EXT_mesh_gpu_instancing" not in glb_json(tmp_path / "merged.glb").get("extensionsUsed", [])
    treekit.write_mesh(tmp_path / "bare.glb", small_tubes)
    assert {m["name"] for m in glb_json(tmp_path / "bare.glb")["meshes"]} == {"bark"}


@pytest.mark.parametrize("name, up", [("m.ply", "y"), ("m.obj", "y"), ("m.obj", "z")])
def test_write_read_round_trip(tmp_path, small_tubes, name, up):
    path = tmp_path / name
    treekit.write_mesh(path, small_tubes, up=up)
    back = treekit.read_mesh(path)
    mesh = small_tubes.mesh
    np.testing.assert_array_equal(back.positions, mesh.positions)
    # OBJ writes flat pairs as quads, whose fans start at a shared corner: the same faces.
    np.testing.assert_array_equal(lowest_first(back.triangles), lowest_first(mesh.triangles))
    assert b"tube mesh" in path.read_bytes()[:200]  # the header says what the file holds


def lowest_first(triangles):
    """Each triangle turned to start at its lowest index (the same face)."""
    t = np.asarray(triangles)
    shift = np.argmin(t, axis=1)
    return np.stack([t[np.arange(len(t)), (shift + k) % 3] for k in range(3)], axis=1)


def test_obj_precision_rounds_within_it_and_is_checked(tmp_path, small_tubes):
    exact, rounded = tmp_path / "exact.obj", tmp_path / "rounded.obj"
    treekit.write_mesh(exact, small_tubes)
    treekit.write_mesh(rounded, small_tubes, obj_precision=1e-3, obj_relative_indices=False)
    back = treekit.read_mesh(rounded)
    error = np.linalg.norm(back.positions - small_tubes.mesh.positions, axis=1)
    assert error.max() <= 1e-3 and error.max() > 1e-4
    assert rounded.stat().st_size < exact.stat().st_size
    assert b" -" not in b"".join(l for l in rounded.read_bytes().splitlines() if l.startswith(b"f "))
    with pytest.raises(treekit.InvalidParameter, match="obj_precision"):
        treekit.write_mesh(tmp_path / "bad.obj", small_tubes, obj_precision=-1.0)


def test_obj_keeps_leaves_apart(tmp_path, small_tree, small_tubes):
    path = tmp_path / "with_leaves.obj"
    leaves = treekit.leaves(small_tree)
    treekit.write_mesh(path, small_tubes, leaves)
    parts = treekit.read_mesh_parts(path)
    assert parts.bark.triangle_count == small_tubes.mesh.triangle_count
    assert parts.leaves.triangle_count == leaves.count * leaves.prototype.triangle_count
    assert parts.holders is None  # OBJ does not carry them
    everything = treekit.read_mesh(path)
    assert everything.triangle_count == parts.bark.triangle_count + parts.leaves.triangle_count


def test_ply_carries_the_vertex_branches(tmp_path, small_tree, small_tubes):
    path = tmp_path / "bark.ply"
    treekit.write_mesh(path, small_tubes)
    parts = treekit.read_mesh_parts(path)
    ids = np.array([b.id for b in small_tree.branches], np.int32)
    np.testing.assert_array_equal(parts.holders, ids[small_tubes.vertex_branch])
    # A plain Mesh has none.
    plain = tmp_path / "plain.ply"
    treekit.write_mesh(plain, small_tubes.mesh)
    assert treekit.read_mesh_parts(plain).holders is None


def test_ply_keeps_leaves_apart(tmp_path, small_tree, small_tubes):
    path = tmp_path / "with_leaves.ply"
    leaves = treekit.leaves(small_tree)
    treekit.write_mesh(path, small_tubes, leaves)
    parts = treekit.read_mesh_parts(path)
    assert parts.bark.triangle_count == small_tubes.mesh.triangle_count
    assert parts.leaves.triangle_count == leaves.count * leaves.prototype.triangle_count
    # The holders are the bark's: the leaf vertices after it are not among them.
    ids = np.array([b.id for b in small_tree.branches], np.int32)
    np.testing.assert_array_equal(parts.holders, ids[small_tubes.vertex_branch])


def test_write_mesh_refusals(tmp_path, small_tree, small_tubes):
    with pytest.raises(treekit.FileError, match=r"x.stl: unknown mesh format '.stl'"):
        treekit.write_mesh(tmp_path / "x.stl", small_tubes)
    foreign = tmp_path / "scene.mtl"
    foreign.write_text("newmtl mine\n")
    with pytest.raises(treekit.InvalidParameter, match=r"scene.mtl: not written by treekit"):
        treekit.write_mesh(tmp_path / "scene.obj", small_tubes)
    assert foreign.read_text() == "newmtl mine\n"
    with pytest.raises(TypeError, match="write_mesh: mesh: expected a treekit.Mesh"):
        treekit.write_mesh(tmp_path / "a.ply", "not a mesh")
    with pytest.raises(treekit.InvalidParameter, match="up: expected 'y' or 'z'"):
        treekit.write_mesh(tmp_path / "a.obj", small_tubes, up="x")


def test_bad_mesh_file_names_the_file_and_the_line(tmp_path):
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(treekit.FileError) as info:
        treekit.read_mesh(bad)
    assert str(info.value) == f"{bad}:4: vertex index 9 out of range (3 defined)"
    with pytest.raises(treekit.FileError, match=rf"^{tmp_path / 'missing.ply'}"):
        treekit.read_mesh(tmp_path / "missing.ply")
