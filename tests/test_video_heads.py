"""Videos of a policy with any heads: a colour per head, the weights panel with a line and
a legend entry per head, the HUD legend, role colours and ``pe-mujoco render --panel`` on
both backends."""

from __future__ import annotations

import itertools

import imageio.v3 as iio
import numpy as np
import pytest
import torch

from pe_mujoco.algos import load_run_policy
from pe_mujoco.algos.common.nets import HEADS, PAPER_HEADS
from pe_mujoco.commands.cli import main
from pe_mujoco.config import make_scenario
from pe_mujoco.envs.render_grid import COLOURS
from pe_mujoco.policies import DEFAULT_HEADS
from pe_mujoco.video.palette import (
    EVADER_COLOUR,
    HOLDING_COLOUR,
    NEUTRAL_COLOUR,
    ROLE_COLOURS,
    TOTAL_COLOUR,
    dominant_roles,
    role_colours,
)
from pe_mujoco.video.player import EpisodePlayer, VideoStyle
from tests.conftest import SIX_HEADS, role_state_colours

BACKENDS = ("grid", "mujoco")
SCENE_COLOURS = {"neutral pursuer": NEUTRAL_COLOUR, "evader": EVADER_COLOUR,
                 "holding": HOLDING_COLOUR, "total": TOTAL_COLOUR,
                 "static": COLOURS["static"], "dynamic": COLOURS["dynamic"],
                 "floor": COLOURS["floor"]}


def _hue(rgb) -> np.ndarray:
    v = np.asarray(rgb, np.float64)
    v = v - v.mean()
    return v / max(np.linalg.norm(v), 1e-9)


def _nearest_head(rgb) -> str:
    """The head whose colour is nearest in hue to a (lit, shaded) pixel."""
    return max(ROLE_COLOURS, key=lambda h: float(_hue(rgb) @ _hue(ROLE_COLOURS[h][1])))


def play(player: EpisodePlayer) -> list[np.ndarray]:
    frames = [player.start()]
    while not player.done:
        frames += player.step()
    return frames


# ---------------------------------------------------------------------------- palette
def test_every_head_has_its_own_colour_off_the_scenes_colours():
    assert list(ROLE_COLOURS) == list(HEADS)
    assert DEFAULT_HEADS == PAPER_HEADS
    colours = {h: np.array(c, np.float64) for h, (_, c) in ROLE_COLOURS.items()}
    for a, b in itertools.combinations(colours, 2):
        assert np.linalg.norm(colours[a] - colours[b]) > 60, (a, b)
    for head, colour in colours.items():
        for what, other in SCENE_COLOURS.items():
            assert np.linalg.norm(colour - np.array(other)) > 60, (head, what)
    labels = [label for label, _ in ROLE_COLOURS.values()]
    assert len(set(labels)) == len(labels)


def test_role_colours_follow_the_named_heads():
    weights = np.array([[0.1, 0.2, 0.3, 0.4], [0.5, 0.1, 0.2, 0.2]])
    heads = ("sep", "hold", "flank", "search")
    np.testing.assert_array_equal(role_colours(weights, heads),
                                  [ROLE_COLOURS["search"][1], ROLE_COLOURS["sep"][1]])
    np.testing.assert_array_equal(role_colours(weights[:, :3]),  # the paper's α β γ
                                  [ROLE_COLOURS["sep"][1], ROLE_COLOURS["goal"][1]])
    with pytest.raises(ValueError, match="weights have 4 columns"):
        role_colours(weights)
    with pytest.raises(ValueError, match=r"heads \['wander'\] have no colour"):
        role_colours(weights, ("sep", "hold", "flank", "wander"))


# ------------------------------------------------------------------ panel and legend
def _fixed_weights_actor(policy, weights) -> None:
    """Make the actor's softmax give ``weights`` whatever it observes (zero head weights,
    log-weight biases): a real Multi-Head actor with parameters chosen by hand."""
    with torch.no_grad():
        policy.actor.heads.weight.zero_()
        policy.actor.heads.bias.copy_(torch.log(torch.tensor(weights)))


@pytest.mark.parametrize("backend", BACKENDS)
def test_panel_draws_a_line_and_a_legend_entry_per_head(backend, six_head_run):
    sc = make_scenario("paper", max_steps=20)
    policy = load_run_policy(six_head_run, sc)
    weights = (0.04, 0.1, 0.16, 0.2, 0.22, 0.28)
    _fixed_weights_actor(policy, weights)
    style = VideoStyle(frames_per_step=2, panel=True, agent=0, width=160, height=320)
    player = EpisodePlayer(sc, backend, {}, policy, 10_003, 3, style)
    try:
        frames = play(player)
    finally:
        player.close()
    assert len(frames) == 3 * 2 + 1 and len({f.shape for f in frames}) == 1
    panel = player.panel
    assert panel.legend == list(SIX_HEADS)
    assert player.hud.legend == [ROLE_COLOURS[h][0] for h in SIX_HEADS] + ["holding", "F_total"]
    # The panel is the right-hand strip of the frame; each head's series lies at its weight.
    strip = frames[-1][:, -panel.width:]
    top, bottom = panel.bands[0]
    x = int(round((panel.left + panel.x_of(3)) / 2))  # half-way through the episode
    for head, w in zip(SIX_HEADS, weights, strict=True):
        y = int(round(float(panel._y((top, bottom), np.array([w]))[0])))
        column = strip[y - 1: y + 2, x]
        assert (column == ROLE_COLOURS[head][1]).all(axis=1).any(), (head, column)
    # Every pursuer holds the largest weight on "hold": all take its colour.
    np.testing.assert_array_equal(role_colours(np.tile(weights, (sc.n_pursuers, 1)),
                                               SIX_HEADS),
                                  np.tile(ROLE_COLOURS["hold"][1], (sc.n_pursuers, 1)))


@pytest.mark.parametrize("backend", BACKENDS)
def test_pursuers_take_their_dominant_heads_colour(backend, six_head_run):
    colours, obs, policy = role_state_colours(
        backend, lambda sc: load_run_policy(six_head_run, sc))
    explained = policy.explain(obs)
    assert tuple(explained["heads"]) == SIX_HEADS
    dominant = [SIX_HEADS[k] for k in dominant_roles(explained["weights"])]
    assert len(set(dominant)) >= 2, dominant  # the state tells colours apart
    for p, rgb in enumerate(colours):
        if backend == "grid":
            assert tuple(rgb.astype(int)) == ROLE_COLOURS[dominant[p]][1], (p, rgb)
        else:
            assert _nearest_head(rgb) == dominant[p], (p, rgb, dominant[p])


# ------------------------------------------------------------------------ the command
@pytest.mark.parametrize("backend", BACKENDS)
def test_render_command_with_the_panel(backend, six_head_run, tmp_path, capsys):
    out = tmp_path / f"{backend}.mp4"
    rc = main(["render", str(six_head_run), "--panel", "--backend", backend, "--steps", "3",
               "--frames-per-step", "2", "--width", "160", "--height", "160",
               "--seed", "10003", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 3 * 2 + 1
    assert frames.shape[2] > 160  # the arena and the panel beside it
    plain = tmp_path / f"{backend}-plain.mp4"
    assert main(["render", str(six_head_run), "--no-hud", "--backend", backend, "--steps", "2",
                 "--frames-per-step", "1", "--width", "160", "--height", "160",
                 "--out", str(plain)]) == 0


def test_without_the_hud_every_heads_arrow_is_drawn(six_head_run):
    """The renderers' own arrows know the paper's three forces; other heads' arrows come
    in their colours all the same. F_search is a unit vector on every pursuer, and without
    the HUD the bodies keep their plain colour, so its hue can only be its arrows'."""
    sc = make_scenario("paper", max_steps=20)
    player = EpisodePlayer(sc, "grid", {}, load_run_policy(six_head_run, sc), 10_003, 1,
                           VideoStyle(frames_per_step=1, hud=False, width=480, height=480))
    try:
        frame = player.start()
    finally:
        player.close()
    assert (frame == ROLE_COLOURS["search"][1]).all(axis=2).sum() > 50
    assert not (frame == ROLE_COLOURS["hold"][1]).all(axis=2).any()  # F_hold = 0: no arrow
