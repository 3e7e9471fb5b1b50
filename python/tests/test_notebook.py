"""docs/notebooks/clipper.ipynb runs from top to bottom (its cells check the study's numbers)."""

import nbformat
from nbclient import NotebookClient

from conftest import ROOT


def test_the_clipper_notebook_runs():
    path = ROOT / "docs" / "notebooks" / "clipper.ipynb"
    nb = nbformat.read(path, as_version=4)
    # Jupyter runs a notebook in its own folder: so does the test.
    NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    ).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    # The drawing and the two figures were made.
    images = [o for o in outputs if "image/svg+xml" in o.get("data", {}) or "image/png" in o.get("data", {})]
    assert len(images) >= 3
