"""``import nurbsray`` loads neither the validation references, nor the
stress suite, nor the Dask layer (``nurbsray.distributed``, nor Dask
itself), nor the viewer; they all still work as attributes and as imports."""

from __future__ import annotations

import subprocess
import sys


def _run(code: str) -> None:
    subprocess.run([sys.executable, "-c", code], check=True)


def test_import_nurbsray_loads_neither_validate_nor_stress():
    _run(
        "import sys, nurbsray\n"
        "lazy = [m for m in ('nurbsray.validate', 'nurbsray.stress', 'nurbsray.distributed', 'dask',\n"
        "                    'nurbsray.viewer', 'jupyter_rfb', 'ipywidgets') if m in sys.modules]\n"
        "assert not lazy, lazy\n"
    )


def test_lazy_subpackages_load_on_attribute_access():
    _run(
        "import sys, nurbsray\n"
        "from nurbsray.validate import compare\n"
        "assert nurbsray.validate.compare is compare\n"
        "assert 'nurbsray.stress' not in sys.modules\n"
        "cases = nurbsray.stress.cases\n"
        "assert 'nurbsray.stress' in sys.modules and callable(cases)\n"
        "assert 'validate' in dir(nurbsray) and 'stress' in dir(nurbsray)\n"
    )


def test_distributed_loads_on_attribute_access_without_dask():
    """``nurbsray.distributed`` imports Dask only when a call needs it."""
    _run(
        "import sys, nurbsray\n"
        "tiles = nurbsray.distributed.tiles\n"
        "assert 'nurbsray.distributed' in sys.modules and 'dask' not in sys.modules\n"
        "assert tiles(5, 3, 2) == [(0, 0, 2, 2), (2, 0, 4, 2), (4, 0, 5, 2), (0, 2, 2, 3), (2, 2, 4, 3), (4, 2, 5, 3)]\n"
        "assert 'distributed' in dir(nurbsray)\n"
    )


def test_import_statements_of_the_subpackages():
    _run(
        "import nurbsray.stress, nurbsray.validate\n"
        "from nurbsray.stress import run_case, Case\n"
        "from nurbsray.validate import Cast, Mesh, Report, tessellation, trimesh_cast, mitsuba_render\n"
        "import nurbsray\n"
        "assert nurbsray.stress.run_case is run_case\n"
    )


def test_viewer_controls_load_without_the_widget():
    """``nurbsray.viewer`` loads on first access; its NumPy part (OrbitControls) does not import jupyter_rfb."""
    _run(
        "import sys, nurbsray\n"
        "ctl = nurbsray.viewer.OrbitControls(nurbsray.scenes.duck().default_camera(8, 8))\n"
        "assert 'nurbsray.viewer' in sys.modules and 'jupyter_rfb' not in sys.modules\n"
        "assert 'Viewer' in dir(nurbsray.viewer) and 'viewer' in dir(nurbsray)\n"
    )


def test_unknown_attribute_still_raises_attribute_error():
    import nurbsray
    import pytest

    with pytest.raises(AttributeError, match="no_such_thing"):
        nurbsray.no_such_thing  # noqa: B018


def test_validate_keeps_every_public_name():
    """The names the single-module ``nurbsray.validate`` exported before it became a package."""
    from nurbsray import validate

    before = {"Mesh", "Cast", "Report", "tessellation", "trimesh_cast", "mitsuba_cast", "mitsuba_sensor",
              "mitsuba_render", "mitsuba_rays", "MITSUBA_AOVS", "analytic", "compare", "UNIT_ROUNDOFF_F32"}
    assert before <= set(validate.__all__)
    assert all(hasattr(validate, n) for n in before)
    assert callable(validate.analytic) and callable(validate.compare)


def test_stress_keeps_every_public_name():
    from nurbsray import stress

    before = {"Case", "Evaluation", "cases", "case_names", "get_case", "run_case", "reference_for", "METHODS",
              "support_matrix", "support_matrix_markdown", "iteration_bound", "check_values", "silhouette_band",
              "basis_matrix"}
    assert before <= set(stress.__all__)
    assert all(hasattr(stress, n) for n in before)
