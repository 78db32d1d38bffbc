"""The example scripts run (small sizes) and write their figures."""
import os
import pathlib
import subprocess
import sys

import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples" / "python"


@pytest.mark.parametrize("script,args", [("single_solve.py", []), ("workspace_map.py", ["6"]),
                                         ("design_comparison.py", ["4"])])
def test_example_runs(script, args, tmp_path):
    pytest.importorskip("matplotlib")
    env = dict(os.environ, MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, str(EXAMPLES / script), str(tmp_path)] + args,
                       capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    png = tmp_path / script.replace(".py", ".png")
    assert png.exists() and png.stat().st_size > 1000
