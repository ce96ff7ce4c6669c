"""The `sfmgnet` command: help for every subcommand, simulate → plot-sim, clear errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from sfmgnet.cli import build_parser, main
from sfmgnet.sim.crowd import SyntheticCrowd

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def subcommands() -> list[str]:
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return sorted(action.choices)


@pytest.mark.parametrize("command", subcommands())
def test_every_subcommand_has_help(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    assert "usage: sfmgnet " + command in capsys.readouterr().out


def test_simulate_then_plot(tmp_path, capsys):
    data = tmp_path / "crowd.npz"
    assert main(["simulate", "--sims", "6", "--seconds", "4", "--seed", "5", "--quiet",
                 "--out", str(data)]) == 0
    out = capsys.readouterr().out
    assert "6 runs" in out and "content sha256" in out
    crowd = SyntheticCrowd.load(data)
    assert crowd.position.shape[:2] == (6, 40)
    assert crowd.metadata["seed"] == 5
    picture = tmp_path / "run.png"
    assert main(["plot-sim", "--data", str(data), "--run", "2", "--out", str(picture)]) == 0
    assert picture.read_bytes()[:8] == PNG_SIGNATURE
    assert picture.stat().st_size > 20_000  # a real figure, not an empty canvas


def test_bad_arguments_are_named(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["simulate", "--sims", "0"])
    assert exit_info.value.code == 2
    assert "--sims" in capsys.readouterr().err
    assert main(["plot-sim", "--data", str(tmp_path / "missing.npz")]) == 1
    assert "--data: no such file" in capsys.readouterr().err
    data = tmp_path / "crowd.npz"
    main(["simulate", "--sims", "2", "--seconds", "1", "--quiet", "--out", str(data)])
    capsys.readouterr()
    assert main(["plot-sim", "--data", str(data), "--run", "5"]) == 1
    assert "run must be in [0, 1]" in capsys.readouterr().err
    np.savez(tmp_path / "other.npz", x=np.zeros(1))
    assert main(["plot-sim", "--data", str(tmp_path / "other.npz")]) == 1
    assert "not a synthetic crowd file" in capsys.readouterr().err


def test_help_does_not_import_torch():
    """``serve --help`` reads the service's settings for its defaults: still no torch (the
    serving modules themselves: tests/test_layers.py)."""
    code = ("import sys, contextlib, io; from sfmgnet.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
            "    try: main(['serve', '--help'])\n"
            "    except SystemExit: pass\n"
            "assert 'SFMGNET_GRPC_PORT' in out.getvalue(), out.getvalue()\n"
            "assert 'torch' not in sys.modules, 'torch imported'")
    subprocess.run([sys.executable, "-c", code], check=True)
