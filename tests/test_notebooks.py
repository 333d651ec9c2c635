"""The notebooks run from top to bottom (with fewer Monte Carlo samples) and
write their figures; they are committed without outputs."""

import json
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))


def test_notebooks_exist_and_have_no_outputs():
    names = [p.name for p in NOTEBOOKS]
    assert names == ["01_paper_homogeneous.ipynb", "02_paper_heterogeneous.ipynb",
                     "03_bounds_explorer.ipynb", "04_sweeps.ipynb"]
    for p in NOTEBOOKS:
        nb = json.loads(p.read_text())
        for cell in nb["cells"]:
            if cell["cell_type"] == "code":
                assert cell["outputs"] == [] and cell["execution_count"] is None, p


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("H2LMI_FIGURES", str(tmp_path))
    monkeypatch.setenv("H2LMI_SAMPLES", "8")
    monkeypatch.setenv("H2LMI_SURVEY", "25")
    monkeypatch.setenv("H2LMI_REPO", str(Path(__file__).resolve().parents[1]))
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError on any failing cell
    pngs = list(tmp_path.glob("*.png"))
    assert pngs and len(list(tmp_path.glob("*.pdf"))) == len(pngs)
    images = [o for c in nb.cells if c.cell_type == "code"
              for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert images, "the notebook displays no figure"
