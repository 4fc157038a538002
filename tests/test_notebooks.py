"""The example notebooks run top to bottom on the CPU without an error; each checks its own numbers against
an independent quantity (an eigenvalue, the stored summaries) in its last cell."""

import pathlib

import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def test_every_example_is_here():
    assert sorted(p.name for p in EXAMPLES.glob("*.ipynb")) == [
        "01_limit_cycle.ipynb", "02_sweep_xarray.ipynb", "03_linear_stability.ipynb"]


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.ipynb")))
def test_the_notebook_runs(name, tmp_path):
    nbclient = pytest.importorskip("nbclient")
    import nbformat

    nb = nbformat.read(EXAMPLES / name, as_version=4)
    assert all(not cell.get("outputs") for cell in nb.cells if cell.cell_type == "code"), "commit it without outputs"
    nbclient.NotebookClient(nb, timeout=240, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
