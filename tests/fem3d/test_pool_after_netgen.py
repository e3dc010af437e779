"""A local process pool started after Netgen/NGSolve is loaded must not hang (forked children used
to deadlock at their first mesh: the figures test hung after the fem3d tests had meshed)."""

import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("ngsolve")

SCRIPT = textwrap.dedent("""
    import nullspot as ns
    from nullspot.fem3d import FEMModel
    from nullspot.parallel import _pool_context, run_tasks
    from tests.fem3d.test_pool_after_netgen import mesh_task

    FEMModel(ns.preset("multi75e-g"), mesh="coarse")   # the parent meshes first
    assert _pool_context().get_start_method() == "forkserver"
    print(run_tasks(mesh_task, ["coarse", "coarse"], workers=2))
""")


def mesh_task(level: str) -> str:
    import nullspot as ns
    from nullspot.fem3d import FEMModel

    FEMModel(ns.preset("multi75e-g"), mesh=level)
    return level


def test_pool_children_mesh_after_the_parent_has_meshed():
    # a hang is the failure: 300 s is ~30× the idle run time
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "['coarse', 'coarse']" in r.stdout


@pytest.mark.skipif(sys.platform == "win32", reason="no fork on Windows")
def test_fork_stays_the_default_when_it_is_safe():
    r = subprocess.run([sys.executable, "-c", "from nullspot.parallel import _pool_context; "
                        "print(_pool_context().get_start_method())"], capture_output=True, text=True, timeout=60)
    assert r.stdout.strip() == "fork"
