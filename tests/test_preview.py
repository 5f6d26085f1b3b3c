import subprocess
import sys

from tests.conftest import ROOT


def test_preview_draws_a_png(tiny_hanging, tmp_path):
    out = tmp_path / "p.png"
    subprocess.run(
        [sys.executable, "-m", "synth.preview", str(tiny_hanging), f"out={out}", "n=4"],
        cwd=ROOT,
        check=True,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
    r = subprocess.run(
        [sys.executable, "-m", "synth.preview", str(tiny_hanging), "bogus=1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert r.returncode != 0 and "bogus" in r.stderr
