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


def test_usage_error_is_reported_with_click_exit_code(capsys):
    assert main(["map", "build"]) == 2  # missing argument and option
    assert "Missing" in capsys.readouterr().err


def test_atomic_outputs_get_normal_permissions(tmp_path):
    import os
    import stat

    from geosense.atomic import output_dir, write_text

    mask = os.umask(0o022)
    try:
        f = write_text(tmp_path / "a.txt", "x")
        with output_dir(tmp_path / "d") as d:
            (d / "inner").write_text("y")
    finally:
        os.umask(mask)
    assert stat.S_IMODE(f.stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o755
