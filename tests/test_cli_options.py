"""The command line's plugin options before or after the command, and what ``kincal show`` says of the workspace."""

from __future__ import annotations

import re
import shutil

import pytest
from conftest import MACHINES

from kincal.commands.cli import main, parse

PLUGIN = '''from kincal.plugin.hookspecs import hookimpl


@hookimpl
def kincal_machine_dirs():
    return []
'''


@pytest.mark.parametrize(
    "argv",
    [["--plugins-dir", "{a}", "plugins"], ["plugins", "--plugins-dir", "{a}"], ["--plugins-dir", "{a}", "plugins", "--plugins-dir", "{b}"]],
    ids=["before", "after", "both"],
)
def test_plugins_dir_is_accepted_before_and_after_the_command(tmp_path, capsys, argv):
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        (tmp_path / name / f"plugin_{name}.py").write_text(PLUGIN)
    argv = [item.format(a=tmp_path / "a", b=tmp_path / "b") for item in argv]
    args = parse(argv)
    assert [p.name for p in args.plugins_dir] == ["a", "b"][: argv.count("--plugins-dir")]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "plugin_a.py  (file" in out and ("plugin_b.py  (file" in out) == (len(args.plugins_dir) == 2)


def test_no_entry_points_is_accepted_after_the_command():
    assert parse(["plugins", "--no-entry-points"]).no_entry_points and parse(["--no-entry-points", "plugins"]).no_entry_points
    assert not parse(["plugins"]).no_entry_points and parse(["plugins"]).plugins_dir == []


def test_show_labels_the_workspace_per_coordinate(capsys):
    assert main(["show", "hexapod_6ups"]) == 0
    line = next(row for row in capsys.readouterr().out.splitlines() if row.startswith("workspace"))
    assert line == "workspace x 0 ± 0.06 m, y 0 ± 0.06 m, z 0.8 ± 0.06 m, rx 0 ± 5 deg, ry 0 ± 5 deg, rz 0 ± 5 deg"
    assert main(["show", "machine_tool_5axis_ac"]) == 0
    line = next(row for row in capsys.readouterr().out.splitlines() if row.startswith("workspace"))
    assert line == "workspace x 0 ± 0.12 m, y 0 ± 0.12 m, z 0.05 ± 0.05 m, i 0 ± 1, j 0 ± 1, k 0.5 ± 0.5"


def test_show_skips_the_workspace_nodes_the_machine_cannot_reach(tmp_path, capsys):
    """The Tsai PKM with a 20 m box: 4 of the 125 grid nodes are unreachable; show examines the other 121 and says so."""
    shutil.copy(MACHINES / "tsai_pkm" / "tsai_pkm.urdf", tmp_path)
    text = (MACHINES / "tsai_pkm" / "tsai_pkm.yaml").read_text()
    assert "  size: [0.38, 0.38, 0.76]" in text
    (tmp_path / "tsai_pkm.yaml").write_text(text.replace("  size: [0.38, 0.38, 0.76]", "  size: [20, 20, 20]"))
    assert main(["show", str(tmp_path / "tsai_pkm.yaml")]) == 0
    out = capsys.readouterr().out
    assert re.search(r"over 121 reachable of 125 poses of the workspace \(a grid of 5 per coordinate\) \(4 unreachable, skipped: "
                     r"the workspace box is larger than the machine reaches there\)", out)
