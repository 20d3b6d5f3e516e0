"""``tetherperch config``: the resolved Scenario as TOML that reads back, the presets, --out."""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from tetherperch.config import ConfigError, Scenario, available_presets, load_scenario


def _sections(sc: Scenario) -> list[str]:
    return [f.name for f in dataclasses.fields(sc) if f.name != "name"]


def _show(cli, *args: str) -> str:
    run = cli("config", "show", *args)
    assert run.code == 0, run.stderr
    return run.stdout


def _read_back(tmp_path: Path, text: str, name: str = "back.toml") -> Scenario:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return load_scenario("paper", config=path)


def test_paper_reads_back_to_the_same_scenario(cli, tmp_path, paper) -> None:
    text = _show(cli)
    data = tomllib.loads(text)  # a TOML file, every section, every field
    for section in _sections(paper):
        obj = getattr(paper, section)
        assert set(data[section]) == {f.name for f in dataclasses.fields(obj)}, section
    assert data["name"] == "paper"
    assert _read_back(tmp_path, text) == paper
    # and through the CLI, as a user would: the same text again
    path = tmp_path / "paper.toml"
    path.write_text(text)
    assert _show(cli, "--config", str(path)) == text.replace(
        "(preset paper)", "(preset paper, then --config)"
    )


def test_each_line_carries_its_unit_and_bounds(cli) -> None:
    lines = _show(cli).splitlines()

    def line(key: str) -> str:
        (hit,) = [ln for ln in lines if ln.startswith(f"{key} =")]
        return hit

    assert line("mass_kg").endswith("# kg; >= 0.02, <= 100")
    assert line("rotor_count").endswith("# integer; >= 2, <= 16")
    assert line("attach_offset_m").endswith("# m; >= 0, <= 2")
    assert line("gamma").endswith("# >= 0.01, < 1")
    assert line("rope_model").endswith("# one of subchains, chain")
    assert line("randomize").startswith("randomize = true ")  # a flag: TOML's bool
    assert line("randomize").endswith("# true or false")
    # a bound that :g would round is written exactly (1.5708 > pi / 2 would be refused)
    assert line("max_tilt_rad").endswith(f"# rad; >= 0.05, <= {math.pi / 2!r}")
    assert line("strike_check_episodes").endswith("# integer; >= 0, <= 100000")
    keyed = [ln for ln in lines if ln and not ln.startswith(("#", "["))]
    assert all("  # " in ln for ln in keyed if not ln.startswith("name ="))
    # the other name of the branch's size, as a comment (the file gives radius_m only)
    assert "# diameter_m = 0.072: another name for 2 x radius_m; give one of the two" in lines


def _random_sets(rng: np.random.Generator, sc: Scenario) -> list[str]:
    """A few fields set to random values within their bounds: floats of 17 digits, ints,
    flags, names."""
    sets = []
    for section in rng.choice(_sections(sc), size=4, replace=False):
        obj = getattr(sc, str(section))
        f = dataclasses.fields(obj)[int(rng.integers(len(dataclasses.fields(obj))))]
        md, value = f.metadata, getattr(obj, f.name)
        if "choices" in md:
            sets.append(f"{section}.{f.name}={rng.choice(md['choices'])}")
        elif md.get("bool"):
            sets.append(f"{section}.{f.name}={rng.choice(['true', 'false'])}")
        elif md.get("int"):
            hi = md["le"] if md.get("le") is not None else value * 4
            sets.append(
                f"{section}.{f.name}={int(rng.integers(md['ge'], min(hi, 4 * value + 4) + 1))}"
            )
        else:  # near the default, a full-precision double (repr must carry it exactly)
            sets.append(
                f"{section}.{f.name}={value * rng.uniform(0.5, 1.5) + rng.uniform(0, 1e-3)!r}"
            )
    return sets


def test_random_sets_read_back_exactly(cli, tmp_path, paper) -> None:
    rng = np.random.default_rng(20)
    checked = 0
    for i in range(40):
        sets = _random_sets(rng, paper)
        try:
            want = load_scenario("paper", sets=sets)
        except ConfigError:  # a draw that breaks a cross-field rule (Eq. 2, the steps)
            continue
        args = [x for s in sets for x in ("--set", s)]
        back = _read_back(tmp_path, _show(cli, *args), f"r{i}.toml")
        assert back == want, sets
        for section in _sections(want):  # floats bit for bit, not approximately
            for f in dataclasses.fields(getattr(want, section)):
                a, b = getattr(back, section), getattr(want, section)
                assert type(getattr(a, f.name)) is type(getattr(b, f.name))
        checked += 1
    assert checked >= 20


def test_odd_names_read_back(tmp_path, cli) -> None:
    name = 'a "quoted" \\ name\twith\u2028odd\x7f chars, é and \U0001f333'
    src = tmp_path / "odd.toml"
    src.write_text(f"name = {_toml_basic(name)}\n", encoding="utf-8")
    text = _show(cli, "--config", str(src))
    assert tomllib.loads(text)["name"] == name
    assert len(text.splitlines()) == len(_show(cli).splitlines())  # still one line each
    assert _read_back(tmp_path, text).name == name


def _toml_basic(text: str) -> str:
    """A TOML basic string by hand (the test's own writer, independent of the command's)."""
    return (
        '"'
        + "".join(
            "\\" + c
            if c in '"\\'
            else (f"\\u{ord(c):04X}" if ord(c) < 0x20 or ord(c) == 0x7F else c)
            for c in text
        )
        + '"'
    )


def test_json_is_the_scenario(cli, paper) -> None:
    d = cli("config", "show", "--json", "--set", "tether.wraps=2").json()
    want = load_scenario("paper", sets=["tether.wraps=2"])
    assert d == {"name": "paper", **want.to_dict()}


def test_out_writes_the_file_and_nothing_on_stdout(cli, tmp_path, paper) -> None:
    out = tmp_path / "sc.toml"
    run = cli("config", "show", "--out", str(out))
    assert run.code == 0, run.stderr
    assert run.stdout == ""
    assert out.read_text() == _show(cli)
    assert load_scenario(config=out) == paper
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sc.toml"]  # no temporary left
    d = cli("config", "show", "--out", str(out), "--json").json()
    assert d == {"config": str(out), "name": "paper"}


@pytest.mark.parametrize(
    ("out", "needle"),
    [
        ("{tmp}", "is a folder"),
        ("{tmp}/sc.txt", "expected a file name ending in .toml"),
        ("{tmp}/missing/sc.toml", "its folder does not exist"),
        ("/proc/sc.toml", "cannot write"),  # a folder that takes no file, even as root
    ],
)
def test_bad_out_is_one_line_and_writes_nothing(cli, tmp_path, out, needle) -> None:
    out = out.format(tmp=tmp_path)
    run = cli("config", "show", "--out", out)
    assert run.code == 2
    assert needle in run.stderr and "--out" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr
    assert run.stdout == "" and list(tmp_path.iterdir()) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_read_only_folder_is_refused(cli, tmp_path) -> None:
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        run = cli("config", "show", "--out", str(folder / "sc.toml"))
    finally:
        folder.chmod(0o700)
    assert run.code == 2 and "cannot write" in run.stderr
    assert list(folder.iterdir()) == []


def test_presets_lists_each_with_its_first_comment(cli) -> None:
    run = cli("config", "presets")
    assert run.code == 0, run.stderr
    d = cli("config", "presets", "--json").json()
    names = [p["name"] for p in d["presets"]]
    assert names == available_presets() and "paper" in names
    root = resources.files("tetherperch") / "presets"
    for p in d["presets"]:
        first = (root / f"{p['name']}.toml").read_text().splitlines()[0]
        assert first == f"# {p['description']}"
        assert p["description"] in run.stdout and p["name"] in run.stdout
    assert d["presets"][0]["description"].startswith("The paper's set-up")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["config", "frob"], "invalid choice: 'frob'"),
        (["config", "presets", "--out", "x.toml"], "only with config show"),
        (["config", "show", "--preset", "nope"], "--preset 'nope': unknown preset"),
        (["config", "show", "--set", "drone.mass_kg=-1"], "drone.mass_kg"),
    ],
)
def test_bad_input_is_one_line_exit_2(cli, tmp_path, args, needle) -> None:
    run = cli(*args, cwd=tmp_path)
    assert run.code == 2
    assert needle in run.stderr and len(run.stderr.strip().splitlines()) == 1
    assert run.stdout == "" and list(tmp_path.iterdir()) == []
