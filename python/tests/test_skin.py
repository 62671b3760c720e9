"""treekit::skin from Python: bind, skin files, SkinRig and deform."""

import json

import numpy as np
import pytest

import treekit
from conftest import BREEZE, run_cli


@pytest.fixture(scope="module")
def skin(small_tree, small_tubes):
    return treekit.bind(small_tubes, small_tree)


@pytest.fixture(scope="module")
def cli_files(tmp_path_factory, small_tree_file):
    """The tubes written, bound and deformed (frame 3 at 24 fps) by the command line."""
    folder = tmp_path_factory.mktemp("skin_cli")
    run_cli("mesh", small_tree_file, "-o", folder / "bark.ply", "--leaves", "none")
    run_cli("bind", folder / "bark.ply", small_tree_file, "-o", folder / "bark.skin")
    run_cli("deform", folder / "bark.skin", small_tree_file, "--forces", BREEZE, "--frames", "3-3",
            "-o", folder / "frame_%04d.ply")
    return folder


def test_bind_is_treekit_bind(cli_files, small_tree_file, small_tubes, skin):
    cli = treekit.read_skin(cli_files / "bark.skin")
    np.testing.assert_array_equal(skin.influence_offsets, cli.influence_offsets)
    np.testing.assert_array_equal(skin.influences, cli.influences)
    np.testing.assert_array_equal(skin.mesh.positions, cli.mesh.positions)
    assert skin.tree_checksum == cli.tree_checksum
    # Bound from the PLY the command line wrote, with the holders it carries: the same binding.
    from_file = treekit.bind(treekit.read_mesh_parts(cli_files / "bark.ply"), treekit.read_tree(small_tree_file))
    np.testing.assert_array_equal(from_file.influences, skin.influences)


def test_influences(small_tree, small_tubes, skin):
    n = small_tubes.mesh.vertex_count
    assert skin.vertex_count == n and skin.branch_count == small_tree.branch_count
    assert skin.tree_checksum == treekit.skin_tree_checksum(small_tree)
    offsets, influences = skin.influence_offsets, skin.influences
    assert offsets.shape == (n + 1,) and offsets[0] == 0 and offsets[-1] == len(influences)
    counts = np.diff(offsets)
    assert counts.min() >= 1 and counts.max() <= 4
    assert influences.dtype.names == ("branch", "u", "offset", "weight") and influences.dtype.itemsize == 24
    np.testing.assert_allclose(np.add.reduceat(influences["weight"], offsets[:-1]), 1.0, rtol=1e-5)
    assert influences["branch"].max() < small_tree.branch_count
    assert np.all((influences["u"] >= 0) & (influences["u"] <= 1))
    # A tube vertex is carried by its own branch first.
    np.testing.assert_array_equal(influences["branch"][offsets[:-1]], small_tubes.vertex_branch)
    assert skin.influences.base is skin and np.shares_memory(skin.influences, skin.influences)
    report = skin.report
    assert report.vertices == n and report.far_vertices == 0
    # A tube's vertices are carried by its own branch (and across a stitched joint by the one
    # it continues): lateral tubes blend with no parent. Without the holders they would.
    assert report.blended_vertices < n // 10
    plain = treekit.bind(small_tubes.mesh, small_tree)
    assert plain.report.blended_vertices > report.blended_vertices


def test_skin_file_round_trip(tmp_path, skin):
    path = tmp_path / "tree.skin"
    skin.write(path)
    back = treekit.read_skin(path)
    assert back.report is None
    np.testing.assert_array_equal(back.influences, skin.influences)
    np.testing.assert_array_equal(back.influence_offsets, skin.influence_offsets)
    assert back.mesh == skin.mesh
    treekit.write_skin(back, tmp_path / "again.skin")
    assert (tmp_path / "again.skin").read_bytes() == path.read_bytes()
    truncated = tmp_path / "truncated.skin"
    truncated.write_bytes(path.read_bytes()[:80])
    with pytest.raises(treekit.FileError, match=rf"^{truncated}: "):
        treekit.read_skin(truncated)


def test_deform_is_treekit_deform(cli_files, small_tree, breeze, skin):
    posed = treekit.pose(small_tree, breeze, 3 / 24)
    mesh = treekit.deform(skin, small_tree, posed)
    cli = treekit.read_mesh_parts(cli_files / "frame_0003.ply").bark  # the frame's leaves are apart
    np.testing.assert_array_equal(mesh.positions, cli.positions)
    np.testing.assert_array_equal(mesh.triangles, skin.mesh.triangles)
    assert np.abs(mesh.positions - skin.mesh.positions).max() > 0.01


def moved_tree(tree, rotate, shift):
    """The tree turned by the 3x3 matrix `rotate` and moved by `shift` (through .tree.json)."""
    data = json.loads(tree.to_json())
    for branch in data["branches"]:
        for cv in branch["cvs"]:
            cv[:3] = (rotate @ np.array(cv[:3], np.float64) + shift).tolist()
    return treekit.Tree.from_json(json.dumps(data))


def test_rig_follows_poses(small_tree, breeze, skin):
    rig = treekit.SkinRig(skin, small_tree)
    assert rig.skin is skin
    rest = rig.deform(small_tree)
    np.testing.assert_allclose(rest.positions, skin.mesh.positions, atol=1e-5)
    posed = treekit.pose(small_tree, breeze, 2.0)
    moved = rig.deform(posed)
    assert moved == treekit.deform(skin, small_tree, posed)
    assert np.abs(moved.positions - skin.mesh.positions).max() > 0.01
    np.testing.assert_allclose(np.linalg.norm(moved.normals, axis=1), 1.0, rtol=1e-4)

    # Under a rigid motion of the tree the mesh makes that motion.
    quarter_turn = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], np.float64)
    shift = np.array([1.0, 2.0, 3.0])
    carried = rig.deform(moved_tree(small_tree, quarter_turn, shift))
    np.testing.assert_allclose(carried.positions, skin.mesh.positions @ quarter_turn.T + shift, atol=2e-4)
    np.testing.assert_allclose(carried.normals, skin.mesh.normals @ quarter_turn.T, atol=2e-3)

    leaves = rig.leaves(posed)
    assert leaves.count == small_tree.leaf_count  # tubes carry every branch, so every leaf
    rest_leaves = treekit.leaves(small_tree)
    np.testing.assert_allclose(rig.leaves(small_tree).positions, rest_leaves.positions, atol=1e-4)
    assert np.abs(leaves.positions - rest_leaves.positions).max() > 0.01


def test_a_skin_refuses_another_tree(skin):
    other = treekit.grow("black_tupelo", seed=4, levels=2)
    with pytest.raises(treekit.InvalidParameter, match="bound to another tree.*checksum"):
        treekit.SkinRig(skin, other)
    with pytest.raises(treekit.InvalidParameter, match="bound to another tree"):
        treekit.deform(skin, other, other)


def test_bind_options_and_errors(small_tree, small_tubes):
    one = treekit.bind(small_tubes.mesh, small_tree, max_influences=1)
    assert np.all(np.diff(one.influence_offsets) == 1)
    assert one.report.blended_vertices == 0
    with pytest.raises(treekit.InvalidParameter, match="max_influences must be 1 to 4"):
        treekit.bind(small_tubes, small_tree, max_influences=5)
    empty = treekit.Mesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32))
    with pytest.raises(treekit.InvalidParameter, match="no vertices"):
        treekit.bind(empty, small_tree)
    with pytest.raises(TypeError, match="bind: mesh: expected"):
        treekit.bind(small_tree, small_tree)
