"""The paper as a profile: ``paper_profile`` switches every beyond-the-paper option off, and
``--paper`` flies it from the command line."""

from __future__ import annotations

import json

from conftest import run_fmon

from fmon import mission


def test_the_paper_profile_resolves_to_the_papers_brain() -> None:
    m = mission.load("exp2_1")
    ours, paper = m.brain_config(), mission.paper_profile(m).brain_config()
    f = ours.formation
    assert (f.adaptive_spacing, f.realised_minima, f.refine, f.fire_constraint) == (
        True, True, True, True,
    )  # fmt: skip
    assert f.fire_gradient
    assert ours.guidance.fire_safe_turns
    assert ours.maps.radii != m.map_radii  # the 20 m fire margin
    p = paper.formation
    assert not p.adaptive_spacing
    assert not p.realised_minima
    assert not p.refine
    assert not p.fire_constraint
    assert not p.fire_gradient
    assert p.va_tau_s == 0.0
    assert not paper.guidance.fire_safe_turns
    assert ours.guidance.sync_when_level
    assert not paper.guidance.sync_when_level  # the paper synchronises in climbs too
    assert not paper.maps.priority  # no refinement: no priority map
    assert paper.maps.radii == m.map_radii  # the paper's augmentation map, no margin
    # what the paper specifies is left alone
    assert paper.formation.constants == f.constants
    assert paper.guidance == type(paper.guidance)(**{
        **{k: getattr(ours.guidance, k) for k in ours.guidance.__slots__},
        "fire_safe_turns": False, "sync_when_level": False,
    })  # fmt: skip
    assert paper.modules == ours.modules


def test_every_switch_of_the_profile_names_a_real_key() -> None:
    m = mission.load("small")
    for section, values in mission.PAPER.items():
        for key in values:
            assert hasattr(getattr(m, section), key), f"[{section}] {key}"
    assert mission.paper_profile(m).mission.profile == "paper"
    assert m.mission.profile == "fmon"


def test_fmon_sim_paper_flies_the_paper_and_says_so(tmp_path) -> None:
    args = ["sim", "--mission", "small", "--duration", "30", "--json", "--out", str(tmp_path)]
    ours = run_fmon(args)
    paper = run_fmon([*args, "--paper"])
    assert ours.returncode == 0, ours.stderr
    assert paper.returncode == 0, paper.stderr
    a, b = json.loads(ours.stdout), json.loads(paper.stdout)
    assert (a["profile"], b["profile"]) == ("fmon", "paper")
    assert a["series"] != b["series"]  # its own outputs: the default run's stay
    assert "_paper_" in b["series"]
