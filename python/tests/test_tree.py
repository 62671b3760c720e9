"""treekit::tree from Python: species, grow, tree files, info, forces, pose, errors, long calls."""

import gc
import os
import signal
import threading
import time

import numpy as np
import pytest

import treekit
from conftest import BREEZE, DATA, cli_json, run_cli


def same_float32(a, b):
    return np.float32(a) == np.float32(b)


# ---- species and grow ---------------------------------------------------------------------------

def test_species_are_the_command_lines():
    assert treekit.species() == cli_json("species", "--json")
    assert treekit.species() == sorted(treekit.species())


@pytest.mark.parametrize("species, seed", [("quaking_aspen", 5), ("black_tupelo", 1)])
def test_grow_matches_treekit_grow_and_info(tmp_path, species, seed):
    path = tmp_path / "cli.tree"
    run_cli("grow", "--species", species, "--seed", seed, "-o", path)
    info = cli_json("info", path, "--json")
    tree = treekit.grow(species, seed=seed)
    assert tree.branch_count == info["branches"]
    assert tree.leaf_count == info["leaves"]
    assert tree.cv_count == info["cvs"]
    assert tree.species == info["species"] == species
    # Bit for bit the tree the command line wrote: same defaults.
    assert tree == treekit.read_tree(path)

    stats = treekit.info(tree)
    d = stats.to_dict()
    for key in ("branches", "cvs", "leaves", "binary_bytes", "quantized_bytes"):
        assert d[key] == info[key], key
    assert same_float32(stats.height, info["height"])
    assert same_float32(stats.trunk_base_radius, info["trunk_base_radius"])
    assert [tuple(np.float32(v) for v in c) for c in stats.bounds] == [
        tuple(np.float32(v) for v in info["bounds"][k]) for k in ("min", "max")]
    assert len(stats.levels) == len(info["levels"])
    for mine, theirs in zip(stats.levels, info["levels"]):
        assert (mine.branches, mine.cvs, mine.leaves) == (theirs["branches"], theirs["cvs"], theirs["leaves"])
        assert mine.total_length == pytest.approx(theirs["total_length"], rel=1e-9)
    assert tree.info().branches == stats.branches


def test_grow_options_mirror_the_command_line(tmp_path):
    path = tmp_path / "cli.tree"
    run_cli("grow", "--species", "weeping_willow", "--seed", 9, "--levels", 2, "--no-leaves", "--no-prune",
            "-o", path)
    tree = treekit.grow("weeping_willow", seed=9, levels=2, leaves=False, prune=False)
    assert tree == treekit.read_tree(path)
    assert tree.leaf_count == 0
    assert max(b.level for b in tree.branches) == 1
    assert tree != treekit.grow("weeping_willow", seed=10, levels=2, leaves=False, prune=False)
    assert tree == treekit.grow("weeping_willow", seed=9, levels=2, leaves=False, prune=False)


def test_grow_from_params_file_text_and_object(tmp_path):
    xml = DATA / "reference" / "weber-penn" / "ca_black_oak.xml"
    path = tmp_path / "oak.tree"
    run_cli("grow", "--params", xml, "--levels", 2, "-o", path)
    from_file = treekit.grow(params=xml, levels=2)
    assert from_file == treekit.read_tree(path)
    assert from_file == treekit.grow(params=str(xml), levels=2)

    willow = treekit.SpeciesParams.bundled("weeping_willow")
    assert willow.name == "weeping_willow"
    text = willow.to_json()
    assert treekit.SpeciesParams.from_json(text) == willow
    reference = treekit.grow("weeping_willow", levels=2)
    assert treekit.grow(params_json=text, levels=2) == reference
    assert treekit.grow(params=willow, levels=2) == reference
    own = tmp_path / "mine.json"
    own.write_text(text)
    assert treekit.grow(params=own, levels=2) == reference
    assert treekit.SpeciesParams.load(own) == willow


def test_a_misspelt_arbaro_parameter_is_refused_or_with_lenient_a_warning(tmp_path):
    xml = tmp_path / "typo.xml"
    xml.write_text("<arbaro><species name='t'><param name='Levels' value='2'/>"
                   "<param name='LeafBnd' value='0.4'/></species></arbaro>")
    with pytest.raises(treekit.FileError, match=r"param LeafBnd: unknown parameter name \(did you mean LeafBend\?\)"):
        treekit.SpeciesParams.load(xml)
    with pytest.warns(UserWarning, match="did you mean LeafBend"):
        params = treekit.SpeciesParams.load(xml, lenient=True)
    assert params.levels == 2


def test_grow_on_a_hand_modelled_trunk(tmp_path):
    trunk_file = tmp_path / "my_trunk.tree.json"
    trunk_file.write_text('{"format":"treekit-tree","version":1,'
                          '"branches":[{"id":0,"cvs":[[0,0,0,0.3],[0.3,0,4,0.2],[1,0.2,8,0.12],[1.6,0.4,12,0.03]]}]}')
    path = tmp_path / "aspen.tree"
    run_cli("grow", "--species", "quaking_aspen", "--trunk", trunk_file, "--levels", 2, "-o", path)
    tree = treekit.grow("quaking_aspen", trunk=trunk_file, levels=2)
    assert tree == treekit.read_tree(path)
    assert tree == treekit.grow("quaking_aspen", trunk=treekit.read_tree(trunk_file), levels=2)
    np.testing.assert_array_equal(tree.branch(0).cvs[0], np.array([0, 0, 0, 0.3], np.float32))

    with pytest.raises(treekit.InvalidParameter, match="exactly one branch"):
        treekit.grow("quaking_aspen", trunk=tree, levels=2)


def test_grow_argument_errors():
    with pytest.raises(treekit.InvalidParameter, match="exactly one of"):
        treekit.grow()
    with pytest.raises(treekit.InvalidParameter, match="exactly one of"):
        treekit.grow("black_tupelo", params_json="{}")
    with pytest.raises(treekit.InvalidParameter, match="unknown species 'birch'.*black_tupelo"):
        treekit.grow("birch")
    with pytest.raises(treekit.InvalidParameter, match=r"levels: value 10 is outside \[1, 9\]"):
        treekit.grow("black_tupelo", levels=10)
    with pytest.raises(treekit.FileError, match=r"params_json: param Shaep: unknown parameter name"):
        treekit.grow(params_json='{"name": "x", "params": {"Shaep": 4}}')
    with pytest.raises(TypeError, match="grow: params: expected a path"):
        treekit.grow(params=42)


# ---- views ------------------------------------------------------------------------------------

def test_branch_arrays_are_read_only_views(small_tree):
    b = small_tree.branch(0)
    cvs, positions, radii = b.cvs, b.positions, b.radii
    assert cvs.dtype == np.float32 and cvs.shape == (len(cvs), 4) and len(cvs) >= 2
    assert np.shares_memory(cvs, positions) and np.shares_memory(cvs, radii)
    assert np.shares_memory(cvs, small_tree.branch(0).cvs)  # the same storage every time
    np.testing.assert_array_equal(positions, cvs[:, :3])
    np.testing.assert_array_equal(radii, cvs[:, 3])
    assert not cvs.flags.writeable
    with pytest.raises(ValueError):
        cvs[0, 0] = 1.0
    assert small_tree.branch(-1).id == small_tree.branches[-1].id
    with pytest.raises(IndexError):
        small_tree.branch(small_tree.branch_count)


def test_views_keep_their_tree_alive():
    tree = treekit.grow("black_tupelo", seed=2, levels=2)
    expected = tree.branch(3).cvs.copy()
    leaves_expected = tree.leaves.copy()
    cvs, leaves = tree.branch(3).cvs, tree.leaves
    del tree
    gc.collect()
    treekit.grow("black_tupelo", seed=5, levels=2)  # reuses freed memory if the tree were gone
    np.testing.assert_array_equal(cvs, expected)
    np.testing.assert_array_equal(leaves, leaves_expected)


def test_leaves_are_a_structured_view(small_tree):
    leaves = small_tree.leaves
    assert len(leaves) == small_tree.leaf_count > 0
    assert leaves.dtype.names == ("branch", "u", "orientation", "scale")
    assert leaves.dtype.itemsize == 28
    assert np.shares_memory(leaves, small_tree.leaves)
    ids = {b.id for b in small_tree.branches}
    assert set(leaves["branch"].tolist()) <= ids
    assert np.all((leaves["u"] >= 0) & (leaves["u"] <= 1))
    np.testing.assert_allclose(np.linalg.norm(leaves["orientation"], axis=1), 1.0, rtol=1e-5)
    assert np.all(leaves["scale"] > 0)


def test_branch_records(small_tree):
    branches = small_tree.branches
    assert len(branches) == small_tree.branch_count
    assert branches[0].parent == -1 and branches[0].level == 0
    for b in branches[1:]:
        parent = small_tree.find_branch(b.parent)
        assert 0 <= parent < len(branches)
        assert 0.0 <= b.parent_u <= 1.0
        assert b.level == branches[parent].level + (0 if b.continues_parent else 1)
    assert small_tree.find_branch(10**9) == -1
    lo, hi = small_tree.bounds()
    assert all(l < h for l, h in zip(lo, hi))
    style = small_tree.style
    assert style.species == "black_tupelo" and style.leaf_shape in ("quad", "blade", "custom")
    assert len(style.bark_color) == 3


# ---- files ------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["t.tree", "t.tree.json"])
def test_write_read_round_trip(tmp_path, small_tree, name):
    path = tmp_path / name
    treekit.write_tree(small_tree, path)
    back = treekit.read_tree(path)
    assert back == small_tree
    for a, b in zip(back.branches, small_tree.branches):
        np.testing.assert_array_equal(a.cvs, b.cvs)
        assert (a.id, a.parent, a.parent_u, a.level) == (b.id, b.parent, b.parent_u, b.level)
    np.testing.assert_array_equal(back.leaves, small_tree.leaves)
    # The command line reads what Python wrote.
    assert cli_json("info", path, "--json")["branches"] == small_tree.branch_count


def test_info_reports_every_stem_of_a_clump(tmp_path, small_tree):
    # Two stems side by side, the second with a branch: a clump, as the command line sees it.
    clump = treekit.Tree.from_json(
        '{"format":"treekit-tree","version":1,"branches":['
        '{"id":0,"cvs":[[0,0,0,0.05],[0.1,0,1,0.02]]},'
        '{"id":1,"cvs":[[0.05,0,0,0.04],[-0.2,0,1.5,0.01]]},'
        '{"id":2,"parent":1,"parent_u":0.5,"level":1,"cvs":[[-0.075,0,0.75,0.01],[-0.5,0,1,0.005]]}]}')
    stats = treekit.info(clump)
    assert [(s.root, s.branches, s.cvs) for s in stats.stems] == [(0, 1, 2), (1, 2, 4)]
    assert same_float32(stats.stems[0].height, 1.0) and same_float32(stats.stems[1].height, 1.5)
    assert stats.stems[1].base == pytest.approx((0.05, 0.0, 0.0))
    assert same_float32(stats.stems[1].base_radius, 0.04)
    path = tmp_path / "clump.tree"
    treekit.write_tree(clump, path)
    info = cli_json("info", path, "--json")
    d = stats.to_dict()
    assert d["stems"] == info["stems"] == 2
    assert [(e["root"], e["branches"], e["leaves"]) for e in d["per_stem"]] == [
        (e["root"], e["branches"], e["leaves"]) for e in info["per_stem"]]
    # A tree on one trunk is one stem holding the whole tree.
    one = small_tree.info()
    assert len(one.stems) == 1 and one.stems[0].branches == one.branches


def test_json_text_and_quantized_files(tmp_path, small_tree):
    text = small_tree.to_json()
    assert treekit.Tree.from_json(text) == small_tree
    path = tmp_path / "q.tree"
    treekit.write_tree(small_tree, path, quantize=True)
    assert path.stat().st_size == small_tree.info().quantized_bytes
    back = treekit.read_tree(path)
    assert back.branch_count == small_tree.branch_count
    np.testing.assert_allclose(back.branch(0).cvs, small_tree.branch(0).cvs, atol=1e-3)
    with pytest.raises(treekit.InvalidParameter, match="quantize"):
        treekit.write_tree(small_tree, tmp_path / "q.tree.json", quantize=True)


def test_bad_tree_files_name_the_file_and_the_field(tmp_path, small_tree):
    bad = tmp_path / "bad.tree.json"
    bad.write_text('{"format":"treekit-tree","version":1,"branches":[{"id":0,"cvs":[[0,0,0,0.1],[0,0,1,-0.1]]}]}')
    with pytest.raises(treekit.FileError) as info:
        treekit.read_tree(bad)
    assert str(info.value) == f"{bad}: branches[0].cvs[1].radius: negative (-0.1)"
    assert isinstance(info.value, treekit.Error) and isinstance(info.value, ValueError)
    assert "\n" not in str(info.value)

    good = tmp_path / "good.tree"
    treekit.write_tree(small_tree, good)
    truncated = tmp_path / "truncated.tree"
    truncated.write_bytes(good.read_bytes()[:100])
    with pytest.raises(treekit.FileError, match=rf"^{truncated}: header.payload_size: .*truncated"):
        treekit.read_tree(truncated)

    missing = tmp_path / "missing.tree"
    with pytest.raises(OSError) as info:  # a FileError is an OSError too
        treekit.read_tree(missing)
    assert isinstance(info.value, treekit.FileError) and str(missing) in str(info.value)

    detached = ('{"format":"treekit-tree","version":1,"branches":['
                '{"id":0,"cvs":[[0,0,0,0.1],[0,0,1,0.05]]},'
                '{"id":1,"parent":0,"parent_u":0.5,"level":1,"cvs":[[5,5,5,0.01],[5,5,6,0.01]]}]}')
    with pytest.raises(treekit.InvalidTree, match="^mine: branch 1"):
        treekit.Tree.from_json(detached, "mine")


# ---- forces and pose ----------------------------------------------------------------------------

def test_forces_from_file_and_text(breeze):
    assert breeze.wind_speed == 5.0
    d = np.array(breeze.wind_direction)
    np.testing.assert_allclose(np.linalg.norm(d), 1.0, rtol=1e-6)
    np.testing.assert_allclose(d / d[0], [1.0, 0.35, 0.0], rtol=1e-6)
    text = treekit.forces_from_json(BREEZE.read_text())
    assert text.wind_velocity((1, 2, 3), 0.5) == breeze.wind_velocity((1, 2, 3), 0.5)
    v = np.array(breeze.wind_velocity((0, 0, 5), 1.0))
    assert 0 < np.linalg.norm(v) < 20 and v[0] > 0
    assert breeze.keyed_force_count == 0 and breeze.collider_count == 0


def test_bad_forces_name_the_source_and_the_field(tmp_path):
    bad = tmp_path / "bad.forces.json"
    bad.write_text('{"format":"treekit-forces","version":1,"wind":{"speed":-3}}')
    with pytest.raises(treekit.FileError) as info:
        treekit.read_forces(bad)
    assert str(info.value) == f"{bad}: wind.speed: negative (-3)"
    with pytest.raises(treekit.FileError, match="^gusts: wind.sped: unknown field"):
        treekit.forces_from_json('{"format":"treekit-forces","version":1,"wind":{"sped":3}}', "gusts")


def segment_lengths(branch):
    return np.linalg.norm(np.diff(branch.positions.astype(np.float64), axis=0), axis=1)


def test_pose_matches_treekit_pose_and_keeps_segment_lengths(tmp_path, small_tree, small_tree_file, breeze):
    posed = treekit.pose(small_tree, breeze, 2.5)
    out = tmp_path / "posed.tree"
    run_cli("pose", small_tree_file, "--forces", BREEZE, "--time", 2.5, "-o", out)
    assert posed == treekit.read_tree(out)

    assert posed.branch_count == small_tree.branch_count
    moved = 0.0
    for rest, bent in zip(small_tree.branches, posed.branches):
        assert (rest.id, rest.parent, rest.parent_u) == (bent.id, bent.parent, bent.parent_u)
        np.testing.assert_array_equal(rest.radii, bent.radii)
        np.testing.assert_allclose(segment_lengths(bent), segment_lengths(rest), rtol=1e-4, atol=1e-6)
        moved = max(moved, float(np.abs(bent.positions - rest.positions).max()))
    assert moved > 0.01  # the breeze moves the tree
    np.testing.assert_array_equal(posed.leaves, small_tree.leaves)
    np.testing.assert_array_equal(posed.branch(0).positions[0], small_tree.branch(0).positions[0])

    loose = treekit.pose(small_tree, breeze, 2.5, accumulate=False)
    out = tmp_path / "loose.tree"
    run_cli("pose", small_tree_file, "--forces", BREEZE, "--time", 2.5, "--no-accumulate", "-o", out)
    assert loose == treekit.read_tree(out)
    assert loose != posed
    assert treekit.pose(small_tree, breeze, 2.5) == posed  # a pure function
    assert treekit.pose(small_tree, breeze, 1.0) != posed


# ---- long calls ---------------------------------------------------------------------------------

def test_progress_reports_and_a_raising_callback_stops_the_work():
    seen = []
    treekit.grow("black_tupelo", progress=lambda stage, fraction: seen.append((stage, fraction)))
    assert seen and {s for s, _ in seen} == {"grow"}
    fractions = [f for _, f in seen]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and all(0 <= f <= 1 for f in fractions)

    class Stop(Exception):
        pass

    calls = []

    def stop(stage, fraction):
        calls.append(fraction)
        if len(calls) == 2:
            raise Stop("enough")

    with pytest.raises(Stop, match="enough"):
        treekit.grow("black_tupelo", progress=stop)
    assert len(calls) == 2  # not called again once cancelled


def test_ctrl_c_cancels_a_long_call():
    def interrupt(stage, fraction):
        os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(treekit.Cancelled, match="^cancelled$") as info:
        treekit.grow("black_tupelo", progress=interrupt)
    assert isinstance(info.value, KeyboardInterrupt) and not isinstance(info.value, treekit.Error)
    # Python's own handler is back: a later Ctrl-C is an ordinary KeyboardInterrupt.
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1)


def test_grow_releases_the_gil():
    window = {}

    def work():
        window["start"] = time.perf_counter()
        treekit.grow("weeping_willow")  # 764k leaves: a tenth of a second or more
        window["end"] = time.perf_counter()

    worker = threading.Thread(target=work)
    ticks = []
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
    worker.join()
    start, end = window["start"], window["end"]
    inner = [t for t in ticks if start + 0.2 * (end - start) < t < end - 0.2 * (end - start)]
    assert len(inner) > 0, "the main thread never ran while grow() worked"
