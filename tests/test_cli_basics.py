import subprocess
import sys

from geosense import __version__
from geosense.cli import main


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"geosense {__version__}"


def test_console_script_runs():
    r = subprocess.run([sys.executable, "-m", "geosense", "--help"], capture_output=True, text=True)
    assert r.returncode == 0
    for group in ("map", "signs", "photos", "simulate", "eval", "demo"):
        assert group in r.stdout


def test_import_is_lazy():
    code = "import sys, geosense; print('pycolmap' in sys.modules, 'geopandas' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.split() == ["False", "False"]
