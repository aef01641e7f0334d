"""The command line: fire preview output, and clean failures."""

from __future__ import annotations

import json
from pathlib import Path

from tests.conftest import run_fmon


def test_fire_preview_json_and_picture(tmp_path: Path) -> None:
    out = tmp_path / "fire.png"
    result = run_fmon(["fire", "preview", "--mission", "small", "--seed", "3", "--out",
                       str(out), "--json"])  # fmt: skip
    assert result.returncode == 0, result.stderr
    record = json.loads(result.stdout)
    assert set(record) == {"mission", "seed", "initial_cells", "final_cells", "updates"}
    assert record["mission"] == "small"
    assert record["seed"] == 3
    assert record["updates"] == 38
    assert record["final_cells"] >= record["initial_cells"] >= 60
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fire_preview_is_deterministic(tmp_path: Path) -> None:
    args = ["fire", "preview", "-m", "small", "--json", "--out", str(tmp_path / "a.png")]
    assert run_fmon(args).stdout == run_fmon(args).stdout


def test_unwritable_output_is_one_line(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    result = run_fmon(["fire", "preview", "-m", "small", "--out", str(blocker / "x.png")])
    assert result.returncode == 1
    assert len(result.stderr.strip().splitlines()) == 1
    assert "cannot write" in result.stderr


def test_unknown_mission_name() -> None:
    result = run_fmon(["fire", "preview", "-m", "nowhere"])
    assert result.returncode == 2
    assert "no such mission" in result.stderr
    assert "exp1" in result.stderr
    assert "Traceback" not in result.stderr


def test_missions_lists_the_bundled_ones() -> None:
    result = run_fmon(["missions"])
    assert result.returncode == 0
    names = [line.split()[0] for line in result.stdout.splitlines()]
    assert {"exp1", "exp2", "exp2_1", "exp3", "exp3_1", "exp4", "exp5", "small"} <= set(names)


def test_version_names_the_release_and_the_checkout() -> None:
    import re
    import subprocess

    import fmon

    r = run_fmon(["--version"])
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"fmon {fmon.__version__}")
    assert re.fullmatch(r"\d+\.\d+\.\d+", fmon.__version__)
    git = subprocess.run(["git", "-C", str(Path(fmon.__file__).parent), "rev-parse",
                          "--short=12", "HEAD"], capture_output=True, text=True)  # fmt: skip
    if git.returncode == 0:  # run from a checkout (CI's clean clone is one)
        assert f"(commit {git.stdout.strip()}" in r.stdout


def test_a_shown_mission_is_a_self_contained_copy_that_flies(tmp_path: Path) -> None:
    """``fmon missions show NAME > copy.toml``, the copy somewhere else: it loads to the
    same mission as the bundled one (the files the bundled one names inlined, their names
    dropped), and flies."""
    import msgspec

    from fmon import mission

    def flown(m: mission.Mission) -> bytes:  # the mission less the names of its files
        blank = {sec: msgspec.structs.replace(getattr(m, sec), **dict.fromkeys(keys, ""))
                 for sec, keys in mission.files.REFERENCES.items()}  # fmt: skip
        return msgspec.msgpack.encode(msgspec.structs.replace(m, **blank))

    for name in mission.bundled_names():
        r = run_fmon(["missions", "show", name])
        assert r.returncode == 0, r.stderr
        copy = tmp_path / name / "copy.toml"
        copy.parent.mkdir()
        copy.write_text(r.stdout)
        assert flown(mission.load(copy)) == flown(mission.load(name)), name
    r = run_fmon(["sim", "--mission", str(tmp_path / "ridge" / "copy.toml"), "--duration", "20",
                  "--out", str(tmp_path / "out"), "--json"])  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["mission"] == "ridge"
    r = run_fmon(["missions", "show", "nope"])
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1


def test_counts_read_as_words(tmp_path: Path) -> None:
    from fmon.cli_common import plural

    assert [plural(n, "UAV") for n in (0, 1, 2)] == ["0 UAVs", "1 UAV", "2 UAVs"]
    r = run_fmon(["sim", "--mission", "small", "--uavs", "1", "--duration", "5", "--out",
                  str(tmp_path)])  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("small: 1 UAV, 5 s of mission in ")
    assert "━" not in r.stdout  # the progress bar went to stderr


def _parameters():
    import typer

    from fmon.cli import app

    def walk(cmd, path):
        if hasattr(cmd, "commands"):
            for name, sub in cmd.commands.items():
                yield from walk(sub, [*path, name])
        else:
            for p in cmd.params:
                yield " ".join(path), p

    yield from walk(typer.main.get_command(app), [])


def test_every_option_says_what_it_is_and_every_quantity_its_unit() -> None:
    import re

    unit = re.compile(r"\b(s|seconds?|mission s|m|m/s|mAh|days?|fraction|per wall second)\b",
                      re.IGNORECASE)  # fmt: skip
    params = list(_parameters())
    assert len(params) > 100  # the whole tree was walked
    quantities = 0
    for where, p in params:
        text = getattr(p, "help", None) or ""
        assert text.strip(), f"fmon {where} {p.name}: no help"
        if p.type_descriptor.annotation is float:  # a quantity: seconds, metres, a ratio
            assert unit.search(text), f"fmon {where} --{p.name}: no unit in {text!r}"
            quantities += 1
    assert quantities >= 15
