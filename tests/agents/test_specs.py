import re
from pathlib import Path

import pytest

from agents.specs import PolicySpecError, builtin_specs, make_policy
from envs.registry import ARENAS

REPO = Path(__file__).resolve().parents[2]


def test_builtin_specs_parse():
    for spec in builtin_specs():
        assert make_policy(spec, "tank").spec == spec


@pytest.mark.parametrize("bad", ["", "heuristic:0", "heuristic:9", "heuristic:x", "random:3", "nope"])
def test_bad_specs_list_the_valid_ones(bad):
    with pytest.raises(PolicySpecError) as err:
        make_policy(bad, "tank")
    assert "heuristic" in str(err.value)


def test_a_pinned_style_draws_only_from_its_ranges():
    bot = make_policy("heuristic:5:reflex=0.85-1,middle_radius=1.2", "sumo")
    assert bot.spec == "heuristic:5:reflex=0.85-1,middle_radius=1.2" and bot.level == 5
    full = make_policy("heuristic:5", "sumo")
    reflexes = []
    for seed in range(40):
        bot.reset(seed)
        full.reset(seed)
        assert 0.85 <= bot.reflex <= 1.0 and bot.middle_radius == 1.2
        assert bot.push_alignment == full.push_alignment  # the unpinned entry keeps its own range
        reflexes.append(full.reflex)
    assert min(reflexes) < 0.85  # the unpinned bot does draw outside the pinned range


@pytest.mark.parametrize("bad, says", [
    ("heuristic:5:foo=1", "no style 'foo'; its styles: push_alignment, middle_radius, reflex"),
    ("heuristic:5:reflex=0.5-1", "reflex=0.5-1 is not inside the heuristic's own range 0.6-1"),
    ("heuristic:5:reflex=2", "reflex=2 is not inside"),
    ("heuristic:5:reflex=1-0.9", "not inside the heuristic's own range 0.6-1 (low first)"),
    ("heuristic:5:reflex=fast", "use NAME=LOW-HIGH"),
    ("heuristic:5:=0.9", "use NAME=LOW-HIGH"),
])
def test_a_bad_style_says_what_is_wrong(bad, says):
    with pytest.raises(PolicySpecError, match=re.escape(says)):
        make_policy(bad, "sumo")


def test_an_arena_without_styles_refuses_a_pinned_style():
    with pytest.raises(PolicySpecError, match="the tank heuristic has no per-episode style"):
        make_policy("heuristic:5:reflex=1", "tank")


@pytest.mark.parametrize("arena", list(ARENAS))
def test_every_built_in_bot_acts_before_its_first_reset(arena):
    """A Python user calls act on a fresh bot; the shooter and soccer bots' episode state used to
    exist only after reset (AttributeError)."""
    from envs.registry import arena_class

    a = arena_class(arena)()
    a.reset(0)
    for spec in ("random", "heuristic:1", "heuristic:5"):
        out = make_policy(spec, arena).act(a.observe(0))
        assert a.controller.validate(out).shape == (a.controller.size,), spec


def test_a_variant_plays_its_familys_heuristic_with_its_own_controls():
    from agents.heuristics.tank import TankHeuristic
    from envs.registry import arena_class

    a = arena_class("tank-stationary")()
    a.reset(0)
    bot = make_policy("heuristic:5", "tank-stationary")
    assert isinstance(bot, TankHeuristic) and bot.arena_cls is arena_class("tank-stationary")
    assert bot.act(a.observe(0)).shape == (2,)  # turret, fire: the move it picks has nowhere to go
    assert make_policy("heuristic:5", "tank").act(a.observe(0)).shape == (4,)  # same features, the tank's 4 controls


def test_an_unknown_spec_suggests_what_was_meant(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mybot.py").write_text("def act(observation):\n    return 0\n")
    with pytest.raises(PolicySpecError, match=r"'mybot.py' \(a Python bot: did you mean 'py:mybot.py'\?\)"):
        make_policy("mybot.py", "tank")
    with pytest.raises(PolicySpecError, match=r"'heurstic:3' \(did you mean 'heuristic:3'\?\)"):
        make_policy("heurstic:3", "tank")
    with pytest.raises(PolicySpecError, match=r"'Random' \(did you mean 'random'\?\)"):
        make_policy("Random", "tank")
    (tmp_path / "model.pt").write_bytes(b"\x80\x04 a torch.save pickle")
    with pytest.raises(PolicySpecError, match=r"'model.pt' \(.pt files are Python pickles, which can run code .* "
                                              r"save the weights as .safetensors"):
        make_policy("model.pt", "tank")
    with pytest.raises(PolicySpecError, match=r"'net.pth' \(no such file; .pth files are Python pickles"):
        make_policy("net.pth", "tank")
    with pytest.raises(PolicySpecError, match=r"unknown policy spec 'zzz'; valid"):  # nothing near: no guess
        make_policy("zzz", "tank")
    (tmp_path / "ens.json").write_text('{"format": 1, "kind": "markov_ensemble"}')
    with pytest.raises(PolicySpecError, match=r"did you mean 'markov:ens.json'\?"):
        make_policy("ens.json", "tank")
    # a checkpoint's name with its suffix mistyped or left off: the file that is there
    for typed, meant in (("static/bots/tank_dqn.safetensor", "static/bots/tank_dqn.safetensors"),
                         ("static/bots/tank_dqn", "static/bots/tank_dqn.safetensors"), ("tank_dqn", "tank_dqn.safetensors")):
        with pytest.raises(PolicySpecError) as refused:
            make_policy(typed, "tank")
        assert f"'{typed}' (no such file; did you mean '{meant}'?)" in str(refused.value)
    with pytest.raises(PolicySpecError, match=r"unknown policy spec 'tank_dqm'; valid"):  # no such file either way
        make_policy("tank_dqm", "tank")
    shipped = (REPO / "static/bots/tank_dqn.safetensors").read_bytes()
    for name in ("run.v2", "run", "model.2024-05-01"):  # dots in a name are no suffix to replace
        (tmp_path / f"{name}.safetensors").write_bytes(shipped)
    for typed, meant in (("run.v2", "run.v2.safetensors"), ("model.2024-05-01", "model.2024-05-01.safetensors"),
                         ("run.safetensr", "run.safetensors")):
        with pytest.raises(PolicySpecError) as refused:
            make_policy(typed, "tank")
        assert f"(no such file; did you mean '{meant}'?)" in str(refused.value), typed


def test_a_stable_baselines3_zip_under_another_name_says_to_play_it_as_sb3(tmp_path, monkeypatch):
    """A bare PATH.zip (a .safetensors path needs no prefix, so the slip is natural), an algorithm's
    name as the prefix, or dqn: / markov: on a zip: each says how an SB3 file is played."""
    import zipfile

    from agents.checkpoint import CheckpointError

    monkeypatch.chdir(tmp_path)
    model = tmp_path / "sumo_ppo.zip"
    with zipfile.ZipFile(model, "w") as z:  # SB3's model.save writes a zip with these two entries
        z.writestr("data", "{}")
        z.writestr("policy.pth", b"")
    plain = tmp_path / "net.pt"
    with zipfile.ZipFile(plain, "w") as z:  # torch.save's zip: no SB3 entries, so no sb3: hint
        z.writestr("archive/data.pkl", b"")
    with pytest.raises(CheckpointError, match=r"refused \(checkpoints must be .safetensors files\)$"):
        make_policy(f"dqn:{plain}", "sumo")
    hint = "a Stable-Baselines3 model file is played as sb3:"
    m, gone = re.escape(str(model)), re.escape(str(tmp_path / "gone.zip"))
    for spec, says in [
        (str(model), rf"unknown policy spec '{m}' \({hint}{m}\); valid: "),
        ("sumo_ppo.zip", rf"unknown policy spec 'sumo_ppo.zip' \({hint}sumo_ppo.zip\); valid: "),
        (str(tmp_path / "gone.zip"), rf"'{gone}' \(no such file; {hint}{gone}\)"),
        (f"ppo:{model}", rf"unknown policy spec 'ppo:{m}' \({hint}{m}\)"),
        ("RecurrentPPO:sumo_ppo.zip", rf"'RecurrentPPO:sumo_ppo.zip' \({hint}sumo_ppo.zip\)"),
        ("qrdqn:sumo_ppo.zip", rf"\({hint}sumo_ppo.zip\)"),  # not difflib's 'dqn:'
        ("sac:gone.zip", rf"\(no such file; {hint}gone.zip\)"),
        ("ppo:static/bots/sumo_ppo.safetensors",  # `train sumo ppo` writes a checkpoint: its path plays it
         r"'ppo:static/bots/sumo_ppo.safetensors' \(a .safetensors checkpoint is played by its path alone: "
         r"static/bots/sumo_ppo.safetensors\)"),
        (f"dqn:{model}", rf"is a zip / torch.save archive, .*refused \(checkpoints must be .safetensors files; "
                         rf"{hint}{m}\)"),
        (f"bc:{model}", rf"\(checkpoints must be .safetensors files; {hint}{m}\)"),
        (f"markov:{model}", rf"is a zip archive, not an ensemble's JSON; {hint}{m}$"),
    ]:
        with pytest.raises((PolicySpecError, CheckpointError), match=says) as err:
            make_policy(spec, "sumo")
        assert "\n" not in str(err.value), spec


def test_a_markov_ensemble_given_as_a_network_says_to_play_it_as_markov(tmp_path):
    from agents.checkpoint import CheckpointError

    ens = tmp_path / "ens.markov.json"
    ens.write_text('{"format": 1, "kind": "markov_ensemble", "arena": "shooter"}')
    with pytest.raises((PolicySpecError, CheckpointError), match=rf"is a Markov ensemble \(JSON\), not a network checkpoint: play it as markov:{ens}"):
        make_policy(f"distilled:{ens}", "shooter")
    other = tmp_path / "notes.json"
    other.write_text('{"a": 1}')
    with pytest.raises((PolicySpecError, CheckpointError), match=r"is a JSON file, not a .safetensors checkpoint"):
        make_policy(f"dqn:{other}", "shooter")


def test_play_pair_takes_spec_strings_as_well_as_policies():
    from agents.play import play_pair

    by_spec = play_pair("sumo", "heuristic:5", "random", seed=1)
    by_policy = play_pair("sumo", make_policy("heuristic:5", "sumo"), make_policy("random", "sumo"), seed=1)
    assert by_spec == by_policy
    with pytest.raises(TypeError, match="b must be a policy .* not int"):
        play_pair("sumo", "random", 3, seed=1)


def test_eps_plays_another_spec_with_that_share_of_random_decisions():
    import numpy as np

    from agents.play import play_pair
    from envs.registry import arena_class

    greedy = make_policy("static/bots/tank_dqn.safetensors", "tank")
    noisy = make_policy("eps:0.25:static/bots/tank_dqn.safetensors", "tank")
    assert noisy.spec == f"eps:0.25:{greedy.spec}"
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(400, len(arena_class("tank").features))).astype(np.float32)
    noisy.reset(7)
    differs = [not np.array_equal(noisy.act(o), greedy.act(o)) for o in obs]
    # a random row differs from the greedy one unless it happens to be it (1 in 8 rows): about 0.25 * 7/8
    assert 0.12 < np.mean(differs) < 0.33, np.mean(differs)
    # paired games stay paired: a reset to a seed replays the same random choices
    runs = []
    for _ in range(2):
        noisy.reset(11)
        runs.append([noisy.act(o).tolist() for o in obs])
    noisy.reset(12)
    assert runs[0] == runs[1] and [noisy.act(o).tolist() for o in obs] != runs[0]
    assert [g.steps for g in play_pair("tank", make_policy("eps:0.3:heuristic:5", "tank"), make_policy("random", "tank"), 3)] \
        == [g.steps for g in play_pair("tank", make_policy("eps:0.3:heuristic:5", "tank"), make_policy("random", "tank"), 3)]
    # one name whatever the spelling; its file is the wrapped bot's (tallies, versions, the Opponent list)
    from agents.specs import canonical_spec, spec_file

    assert canonical_spec("eps:0.050:./static/bots/tank_dqn.safetensors") == f"eps:0.05:{greedy.spec}" == noisy.spec.replace("0.25", "0.05")
    assert spec_file("eps:0.05:static/bots/tank_dqn.safetensors") == spec_file("static/bots/tank_dqn.safetensors") is not None
    for bad in ("eps:1.5:random", "eps:x:random", "eps:0.05", "eps:0.05:nosuch", "eps:0.5:eps:0.5:random"):
        with pytest.raises(PolicySpecError):
            make_policy(bad, "tank")
    with pytest.raises(PolicySpecError, match="use eps:EPS:SPEC with EPS from 0 to 1"):
        make_policy("eps:1.5:random", "tank")


def test_a_bare_file_name_finds_the_models_folder_as_the_ui_lists_it(tmp_path, monkeypatch):
    import shutil

    from agents.specs import locate_file, models_dir

    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    monkeypatch.chdir(tmp_path)
    folder = models_dir()
    folder.mkdir(parents=True)
    shutil.copy(Path(__file__).resolve().parents[2] / "static/bots/tank_dqn.safetensors", folder / "mine.safetensors")
    (folder / "mine.zip").write_bytes(b"PK")
    # as `train` says to pick it: by its file name, from any working folder
    assert make_policy("mine.safetensors", "tank").spec == str((folder / "mine.safetensors").resolve())
    assert locate_file("mine.zip") == (folder / "mine.zip").resolve()  # (sb3:mine.zip reads the same path)
    assert locate_file("tank_dqn.safetensors").parent.name == "bots"  # a shipped bot's name stays the shipped bot
    shutil.copy(folder / "mine.safetensors", tmp_path / "mine.safetensors")  # the working folder's own comes first
    assert make_policy("mine.safetensors", "tank").spec == str(tmp_path / "mine.safetensors")
    assert locate_file("elsewhere/mine.safetensors") is None  # a path with a folder is read where it says
