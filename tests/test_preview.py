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


def test_summary_prints_and_saves(tiny_hanging, tmp_path, capsys):
    import json

    from synth.summary import main

    out = tmp_path / "s" / "summary.json"
    assert main([str(tiny_hanging), f"out={out}"]) == 0
    saved = json.loads(out.read_text())
    assert saved["num_examples"] == 6 and json.loads(capsys.readouterr().out) == saved
    assert main(["nope.txt"]) == 2
