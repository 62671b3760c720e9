"""Shared fixtures of the treekit Python tests.

The tests read only the repository (data/), the build folder (the module and the treekit
command line) and pytest's tmp_path; CTest sets TREEKIT_CLI and TREEKIT_DATA_DIR, and
without them both are found from the module's place in the build folder.
"""

import json
import os
import pathlib
import subprocess

import pytest

import treekit

REPO = pathlib.Path(__file__).resolve().parents[2]
DATA = pathlib.Path(os.environ.get("TREEKIT_DATA_DIR", REPO / "data"))
BREEZE = DATA / "forces" / "breeze.json"


def cli_path():
    """The treekit command line of the same build as the module."""
    if "TREEKIT_CLI" in os.environ:
        return pathlib.Path(os.environ["TREEKIT_CLI"])
    return pathlib.Path(treekit.__file__).resolve().parent.parent / "bin" / "treekit"


def run_cli(*args, cwd=None):
    """Runs `treekit ARGS...`; returns its standard output, fails the test on a non-zero exit."""
    done = subprocess.run([str(cli_path()), *map(str, args)], cwd=cwd, capture_output=True, text=True)
    assert done.returncode == 0, f"treekit {' '.join(map(str, args))}: {done.stderr}"
    return done.stdout


def cli_json(*args, cwd=None):
    return json.loads(run_cli(*args, cwd=cwd))


# A small tree (51 branches, 237 leaves) for everything that meshes, fillets and binds.
SMALL = dict(species="black_tupelo", seed=3, levels=2)


@pytest.fixture(scope="session")
def small_tree():
    return treekit.grow(SMALL["species"], seed=SMALL["seed"], levels=SMALL["levels"])


@pytest.fixture(scope="session")
def small_tree_file(tmp_path_factory, small_tree):
    """The same tree grown by the command line."""
    path = tmp_path_factory.mktemp("cli") / "small.tree"
    run_cli("grow", "--species", SMALL["species"], "--seed", SMALL["seed"], "--levels", SMALL["levels"], "-o", path)
    return path


@pytest.fixture(scope="session")
def breeze():
    return treekit.read_forces(BREEZE)


@pytest.fixture(scope="session")
def small_tubes(small_tree):
    return treekit.tubes(small_tree)
