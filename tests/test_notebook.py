"""The v_max ablation notebook runs top to bottom at a tiny size, so it cannot rot."""

import os

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.slow
def test_vmax_ablation_notebook_executes(monkeypatch):
    monkeypatch.setenv("SAJAX_NOTEBOOK_SMOKE", "1")
    monkeypatch.setenv("PYTHONPATH", ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    nb = nbformat.read(os.path.join(ROOT, "experiments", "notebooks", "vmax_ablation.ipynb"), as_version=4)
    NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": ROOT}}).execute()
    printed = "".join(o.get("text", "") for o in nb.cells[-1].outputs)
    assert "SpeedAug v_max=3" in printed or "speedaug 3" in printed
