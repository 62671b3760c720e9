"""treekit::meshops from Python: check_mesh and its report."""

import json
import os
import signal

import numpy as np
import pytest

import treekit
from conftest import run_cli
from test_mesh import unit_cube


def test_a_unit_cube_passes():
    report = treekit.check_mesh(treekit.Mesh(*unit_cube()))
    assert report.passed()
    assert (report.vertices, report.triangles, report.component_count, report.failed_components) == (8, 12, 1, 0)
    assert report.volume == pytest.approx(1.0, rel=1e-12)
    c = report.components[0]
    assert c.passed() and c.closed and c.outward_oriented and c.problems == []
    assert (c.euler_characteristic, c.genus, c.edges) == (2, 0, 18)
    np.testing.assert_array_equal(np.sort(c.triangle_indices), np.arange(12))
    assert report.min_angle_min == pytest.approx(45.0, abs=1e-9)
    assert report.dihedral_max == pytest.approx(90.0, abs=1e-9)


def test_broken_cubes_fail_for_their_reasons():
    positions, triangles = unit_cube()
    inside_out = treekit.check_mesh(treekit.Mesh(positions, triangles[:, ::-1].copy()))
    assert not inside_out.passed()
    c = inside_out.components[0]
    assert c.closed and c.consistently_oriented and not c.outward_oriented
    assert c.volume == pytest.approx(-1.0) and c.problems

    open_box = treekit.check_mesh(treekit.Mesh(positions, triangles[1:].copy()))
    assert not open_box.passed()
    assert open_box.components[0].boundary_edges == 3 and not open_box.components[0].closed

    flipped = triangles.copy()
    flipped[0] = flipped[0, ::-1]
    assert treekit.check_mesh(treekit.Mesh(positions, flipped)).components[0].inconsistent_edges == 3

    empty = treekit.check_mesh(treekit.Mesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)))
    assert not empty.passed() and empty.triangles == 0


def test_crossing_cubes_are_self_intersecting():
    p, t = unit_cube()
    two = treekit.Mesh(np.vstack([p, p + 0.5]).astype(np.float32), np.vstack([t, t + 8]).astype(np.uint32))
    # Separate components may cross (lateral tubes pierce their parents by design) ...
    assert treekit.check_mesh(two).passed()
    # ... one component may not: a half-size cube in the corner of the first, sharing its
    # vertex 7 (1, 1, 1), with faces lying in the big cube's faces.
    small = 0.5 * p[:7] + 0.5
    remap = np.array([8, 9, 10, 11, 12, 13, 14, 7], np.uint32)
    joined = treekit.Mesh(np.vstack([p, small]).astype(np.float32), np.vstack([t, remap[t]]).astype(np.uint32))
    report = treekit.check_mesh(joined)
    assert report.component_count == 1 and not report.passed()
    assert report.components[0].self_intersections > 0
    skipped = treekit.check_mesh(joined, self_intersections=False)
    assert not skipped.self_intersections_checked and skipped.components[0].self_intersections == 0


def test_tubes_pass_and_the_report_is_treekit_checks(tmp_path, small_tubes):
    report = treekit.check_mesh(small_tubes)
    assert report.passed(), report.to_text()
    assert report.triangles == small_tubes.mesh.triangle_count
    assert report.component_count == len(small_tubes.pieces)
    assert all(c.genus == 0 for c in report.components)

    path = tmp_path / "bark.ply"
    treekit.write_mesh(path, small_tubes)
    done = json.loads(run_cli("check", path, "--json"))
    mine = json.loads(report.to_json())
    assert mine == done
    assert mine["passed"] is True and mine["triangles"] == report.triangles
    assert str(report) == report.to_text() and "passed" in report.to_text()


def test_mesh_parts_count_leaf_cards_apart(tmp_path, small_tree, small_tubes):
    path = tmp_path / "tree.obj"
    leaves = treekit.leaves(small_tree)
    treekit.write_mesh(path, small_tubes, leaves)
    parts = treekit.read_mesh_parts(path)
    report = treekit.check_mesh(parts, self_intersections=False)
    assert report.passed()
    assert report.leaf_cards == leaves.count
    assert report.leaf_triangles == leaves.count * leaves.prototype.triangle_count
    assert report.triangles == small_tubes.mesh.triangle_count
    # All of it as one mesh: the open leaf cards fail.
    assert not treekit.check_mesh(treekit.read_mesh(path), self_intersections=False).passed()


def test_check_reports_progress_and_stops_on_ctrl_c(small_tubes):
    stages = []
    treekit.check_mesh(small_tubes, progress=lambda s, f: stages.append((s, f)))
    assert stages[0] == ("check", 0.0) and stages[-1] == ("check", 1.0)

    def interrupt(stage, fraction):
        if fraction >= 0.5:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(treekit.Cancelled):
        treekit.check_mesh(small_tubes, progress=interrupt)
