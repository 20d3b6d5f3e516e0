"""``tetherperch twin-model``: a readable MJCF that MuJoCo loads to the twin's own model."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from tetherperch.approach import plan_approach  # noqa: E402
from tetherperch.twin.model import build_model  # noqa: E402

#: MuJoCo's XML writer keeps 6 significant digits: a value read back is within half a unit
#: of the sixth.
WRITER_RTOL = 5e-6


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> tuple[Path, dict]:
    from conftest import run_cli_in_process

    out = tmp_path_factory.mktemp("twin") / "twin.xml"
    run = run_cli_in_process("twin-model", "--out", str(out), "--json")
    assert run.code == 0, run.stderr
    return out, run.json()


def test_mujoco_loads_the_twins_own_model(written, paper) -> None:
    path, info = written
    m = mujoco.MjModel.from_xml_path(str(path))
    own = build_model(paper).model
    for key in ("nq", "nv", "nbody", "ngeom", "neq", "nu", "njnt", "nsensor"):
        assert getattr(m, key) == getattr(own, key), key
    assert [m.body(i).name for i in range(m.nbody)] == [own.body(i).name for i in range(own.nbody)]
    np.testing.assert_allclose(m.body_mass, own.body_mass, rtol=WRITER_RTOL)
    np.testing.assert_allclose(m.body_inertia, own.body_inertia, rtol=WRITER_RTOL, atol=1e-15)
    np.testing.assert_allclose(m.geom_size, own.geom_size, rtol=WRITER_RTOL)
    assert m.opt.timestep == own.opt.timestep
    assert info["nq"] == own.nq and info["nbody"] == own.nbody and info["nkey"] == 1
    assert info["total_mass_kg"] == pytest.approx(
        paper.drone.mass_kg + paper.tether.kit_mass_kg, rel=WRITER_RTOL
    )


def test_the_file_is_readable_one_element_per_line(written) -> None:
    path, info = written
    lines = path.read_text().splitlines()
    assert len(lines) > 50 and info["lines"] == len(lines)
    depth = 0
    for ln in lines:
        tag = ln.strip()
        if not tag:
            continue
        assert re.fullmatch(r"<[^<>]*>", tag), ln  # one element per line
        if tag.startswith("</"):
            depth -= 1
        indent = len(ln) - len(ln.lstrip(" "))
        assert indent == 2 * depth, ln  # indented by its depth
        if not tag.startswith("</") and not tag.endswith("/>"):
            depth += 1
    assert depth == 0


def test_start_key_is_the_missions_start(written, paper) -> None:
    path, _ = written
    m = mujoco.MjModel.from_xml_path(str(path))
    k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "start")
    assert k >= 0
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, k)
    mujoco.mj_forward(m, d)
    drone = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "drone")
    weight = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "weight")
    start = plan_approach(paper, "figure8").pos_m[0]
    np.testing.assert_allclose(d.xpos[drone], start, atol=1e-5)
    # the rope hangs straight down from the tether point, its full length
    below = start - [0.0, 0.0, paper.drone.attach_offset_m + paper.tether.length_m]
    np.testing.assert_allclose(d.xpos[weight], below, atol=1e-4)
    assert not d.qvel.any()


def test_inplane_swing(cli, tmp_path) -> None:
    out = tmp_path / "inplane.xml"
    run = cli("twin-model", "--out", str(out), "--swing", "inplane", "--json")
    assert run.code == 0, run.stderr
    assert run.json()["swing"] == "inplane"
    mujoco.MjModel.from_xml_path(str(out))


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--out", "{tmp}"], "is a folder"),
        (["--out", "{tmp}/twin.mjcf"], "expected a file name ending in .xml"),
        (["--out", "{tmp}/missing/twin.xml"], "its folder does not exist"),
        (["--out", "/proc/twin.xml"], "cannot write"),  # takes no file, even as root
        (["--out", "{tmp}/t.xml", "--swing", "loop"], "--swing 'loop'"),
        (["--out", "{tmp}/t.xml", "--set", "drone.rotor_count=3"], "drone.rotor_count"),
        (["--out", "{tmp}/t.xml", "--set", "twin.rope_axial_stiffness_n=300"], "rope_axial"),
    ],
)
def test_bad_input_is_one_line_exit_2_nothing_written(cli, tmp_path, args, needle) -> None:
    run = cli("twin-model", *[a.format(tmp=tmp_path) for a in args])
    assert run.code == 2, run.stderr
    assert needle in run.stderr and "Traceback" not in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
    assert run.stdout == "" and list(tmp_path.iterdir()) == []


def test_out_is_required(cli) -> None:
    run = cli("twin-model")
    assert run.code == 2 and "--out" in run.stderr
