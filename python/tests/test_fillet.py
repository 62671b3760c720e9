"""treekit::fillet from Python: make_hero_mesh, its summary, and what it writes."""

import re

import numpy as np
import pytest

import treekit
from conftest import run_cli

COARSE = 20  # voxels per trunk base radius (default 24): 5 branches voxelized, for speed


@pytest.fixture(scope="module")
def hero(small_tree):
    return treekit.make_hero_mesh(small_tree, voxels_per_trunk_radius=COARSE)


def test_hero_mesh_is_what_treekit_fillet_writes(tmp_path, small_tree_file, hero):
    cli = tmp_path / "cli.ply"
    printed = run_cli("fillet", small_tree_file, "-o", cli, "--leaves", "none", "--voxels-per-trunk-radius", COARSE)
    mine = tmp_path / "py.ply"
    treekit.write_mesh(mine, hero)
    assert mine.read_bytes() == cli.read_bytes()
    # The summary line up to the stage times (which are measured).
    line = hero.summary_line()
    assert line == hero.summary.line() == str(hero.summary) == treekit.summary_line(hero.summary)
    untimed = line.split(" · shapes ")[0]
    assert printed.startswith(f"{cli}: {untimed} · ")
    assert re.search(r"voxel [0-9.]+ m", line)


def test_hero_surface_and_twigs(small_tree, hero):
    s = hero.summary
    assert s.shapes > 1 and s.junctions >= 1
    assert hero.hero.triangle_count == s.faces_after > 0
    assert hero.twigs.triangle_count == s.twig_faces > 0
    assert hero.mesh.vertex_count == hero.hero.vertex_count + hero.twigs.vertex_count
    assert hero.mesh.triangle_count == hero.hero.triangle_count + hero.twigs.triangle_count
    assert hero.hero.normals is not None
    assert s.voxel == pytest.approx(small_tree.info().trunk_base_radius / COARSE, rel=1e-5)
    assert [st.name for st in s.stages][:3] == ["shapes", "fillets", "voxelize"]
    assert s.total_seconds() == pytest.approx(sum(st.seconds for st in s.stages))

    # One closed, genus-0 hero surface; every twig piece closed too.
    report = treekit.check_mesh(hero.hero)
    assert report.passed(), report.to_text()
    assert report.component_count == 1 and report.components[0].genus == 0
    assert treekit.check_mesh(hero.twigs, self_intersections=False).passed()

    # Who carries each vertex: the hero surface (-1) by the voxelized branches, a twig by its tube's branch.
    n_hero = hero.hero.vertex_count
    assert np.all(hero.holders[:n_hero] == -1)
    ids = np.array([b.id for b in small_tree.branches], np.int32)
    np.testing.assert_array_equal(hero.holders[n_hero:], ids[hero.twig_branch])
    assert len(hero.hero_branches) == s.shapes


def test_hero_arrays_are_views(hero):
    assert np.shares_memory(hero.hero.positions, hero.hero.positions)
    assert hero.hero.positions.base is not None and not hero.hero.positions.flags.writeable
    mesh = hero.mesh
    assert mesh.positions.base is mesh
    np.testing.assert_array_equal(mesh.positions[: hero.hero.vertex_count], hero.hero.positions)


def test_hero_options(small_tree, hero):
    bare = treekit.make_hero_mesh(small_tree, voxels_per_trunk_radius=COARSE, twigs=False)
    assert bare.twigs.triangle_count == 0 and bare.summary.twig_faces == 0
    assert bare.hero == hero.hero
    target = hero.hero.triangle_count // 4
    decimated = treekit.make_hero_mesh(small_tree, voxels_per_trunk_radius=COARSE, twigs=False, target_faces=target)
    assert decimated.hero.triangle_count <= target
    assert decimated.summary.faces_before == hero.summary.faces_before
    assert treekit.check_mesh(decimated.hero).passed()


def test_hero_option_errors(small_tree):
    with pytest.raises(treekit.InvalidParameter, match=r"min_radius_voxels: value 0.5 is outside \[1, 1000\]"):
        treekit.make_hero_mesh(small_tree, min_radius_voxels=0.5)
    with pytest.raises(treekit.InvalidParameter, match="target_faces or max_error, not both"):
        treekit.make_hero_mesh(small_tree, target_faces=10, max_error=0.01)
    with pytest.raises(treekit.InvalidParameter, match=r"voxel size 0.000100 m needs about .* than max_voxels 1000"):
        treekit.make_hero_mesh(small_tree, voxel=1e-4, max_voxels=1000)


def test_fillet_stops_when_its_progress_callback_raises(small_tree):
    seen = []

    def stop(stage, fraction):
        seen.append(stage)
        if stage == "voxelize":
            raise RuntimeError("stop at voxelize")

    with pytest.raises(RuntimeError, match="stop at voxelize"):
        treekit.make_hero_mesh(small_tree, voxels_per_trunk_radius=COARSE, progress=stop)
    assert "voxelize" in seen and "decimate" not in seen


def test_whole_tree_hero_is_what_treekit_fillet_writes(tmp_path, small_tree, small_tree_file):
    # A tenth of the trunk's base radius: the trunk and its nine thickest branches on one surface.
    hero = treekit.make_whole_tree_hero(small_tree, min_radius_fraction=0.1)
    s = hero.summary
    assert s.hero_min_radius == pytest.approx(0.1 * small_tree.info().trunk_base_radius, rel=1e-5)
    assert s.eligible_junctions >= 1 and s.junctions == s.eligible_junctions
    report = treekit.check_mesh(hero.hero)
    assert report.passed(), report.to_text()
    assert report.component_count == 1 and report.components[0].genus == 0
    assert len(hero.hero_branches) == s.shapes
    cli = tmp_path / "cli.ply"
    run_cli("fillet", small_tree_file, "-o", cli, "--leaves", "none", "--hero-min-radius", "10%")
    mine = tmp_path / "py.ply"
    treekit.write_mesh(mine, hero)
    assert mine.read_bytes() == cli.read_bytes()
    with pytest.raises(treekit.Error, match="min_radius_fraction"):
        treekit.make_whole_tree_hero(small_tree, min_radius_fraction=2.0)
    with pytest.raises(treekit.Error, match="hero-min-radius"):
        treekit.make_whole_tree_hero(small_tree, min_radius=100.0)
    # The rings the tolerance alone places, as --window-rings 0 writes them.
    sparse = treekit.make_whole_tree_hero(small_tree, min_radius_fraction=0.1, window_rings=0.0)
    sparse_cli = tmp_path / "sparse.ply"
    run_cli("fillet", small_tree_file, "-o", sparse_cli, "--leaves", "none", "--hero-min-radius", "10%",
            "--window-rings", "0")
    sparse_mine = tmp_path / "sparse_py.ply"
    treekit.write_mesh(sparse_mine, sparse)
    assert sparse_mine.read_bytes() == sparse_cli.read_bytes()
    assert sparse_mine.read_bytes() != mine.read_bytes()
    with pytest.raises(treekit.Error, match="window_rings"):
        treekit.make_whole_tree_hero(small_tree, min_radius_fraction=0.1, window_rings=-1.0)
