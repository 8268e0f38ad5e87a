"""``playground demos`` end to end through ``main``, on real datasets in tmp_path."""

from __future__ import annotations

import csv
import json
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from playground.cli import main
from playground.demos import DatasetError, load_demonstrations, scan, summary
from playground.recorder import load_dataset


def run_json(capsys, *argv) -> dict:
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def seeded_root(tmp_path_factory) -> Path:
    """A root with a tank dataset (two opponents, DART) and a sumo dataset."""
    root = tmp_path_factory.mktemp("datasets")
    common = ["--root", str(root), "--json", "--time-limit", "4"]
    assert main(["demos", "generate", "--arena", "tank", "--minutes", "0.2", "--player", "Tess", "--dart", "0.2", "--seed", "5", *common]) == 0
    assert main(["demos", "generate", "--arena", "tank", "--minutes", "0.1", "--player", "Tess", "--opponent", "random", *common]) == 0
    assert main(["demos", "generate", "--arena", "sumo", "--minutes", "0.1", "--player", "Sam", *common]) == 0
    return root


def fresh(seeded_root: Path, tmp_path: Path) -> Path:
    root = tmp_path / "root"
    shutil.copytree(seeded_root, root)
    return root


def test_generate_records_whole_rounds_with_alternating_seats(seeded_root):
    ds = load_dataset("playground/tank/tess-v0", seeded_root)
    metas = list(ds.storage.get_episode_metadata(range(ds.total_episodes)))
    seeds = [int(m["seed"]) for m in metas]  # two runs into it, the second without --seed: no round twice
    assert len(set(seeds)) == len(seeds) and seeds[0] == 5
    seats = [m["seat"] for m in metas]
    assert seats == [int(m["seed"]) % 2 for m in metas] and seats[:4] == [1, 0, 1, 0]  # the seat is the seed's
    opponents = [m["opponent"] for m in metas]
    assert "heuristic:3" in opponents and "random" in opponents
    dart = [m["dart_level"] for m in metas if m["opponent"] == "heuristic:3"]
    assert all(d == pytest.approx(0.2) for d in dart)
    assert sum(m["duration_s"] for m in metas if m["opponent"] == "heuristic:3") >= 12.0
    assert all(m["input_device"] == "script" and m["extra"]["teacher"] == "heuristic:5" for m in metas)
    noisy = [ep for ep, m in zip(ds.iterate_episodes(), metas) if m["opponent"] == "heuristic:3"]
    assert any(np.abs(ep.infos["dart_noise"]).sum() > 0 for ep in noisy)
    assert ds.recover_environment(opponent="random").reset(seed=0)[0].shape == ds.observation_space.shape


def test_generate_is_reproducible(tmp_path, capsys):
    out = []
    for name in ("a", "b"):
        r = run_json(capsys, "demos", "generate", "--root", str(tmp_path), "--player", name, "--minutes", "0.05",
                     "--dart", "0.3", "--seed", "2", "--json")
        out.append([ep.actions for ep in load_dataset(r["dataset_id"], tmp_path)])
    assert len(out[0]) == len(out[1])
    for x, y in zip(*out):
        np.testing.assert_array_equal(x, y)
    # a second run under the same name appends, and says so (a bot trained on it saw fewer rounds)
    assert main(["demos", "generate", "--root", str(tmp_path), "--player", "a", "--minutes", "0.05", "--seed", "9"]) == 0
    n = len(out[0])
    assert f"appended to the {n} rounds it held ({n} -> " in capsys.readouterr().out


def test_generate_records_no_copy_of_a_round_it_holds(tmp_path, capsys):
    # a scripted teacher replays a seed bit for bit: a rerun with the same --seed would append copies
    common = ["demos", "generate", "--root", str(tmp_path), "--player", "c", "--time-limit", "2", "--json"]
    first = run_json(capsys, *common, "--minutes", "0.05", "--seed", "0")
    assert first["rounds"] >= 2
    assert main([*common, "--minutes", "0.05", "--seed", "0"]) == 2
    err = capsys.readouterr().err
    assert "seed 0 is already recorded with this teacher, opponent, noise and time limit (episode 0), so its round " \
           "would be a copy" in err
    assert f"start after the highest seed held ({first['rounds'] - 1})" in err
    assert load_dataset("playground/tank/c-v0", tmp_path).total_episodes == first["rounds"]  # nothing appended
    assert run_json(capsys, *common, "--minutes", "0.02", "--seed", "0", "--opponent", "random")["rounds"] == 1  # not a copy
    longer = [a if a != "2" else "3" for a in common]  # another time limit: another game from the same seed
    assert run_json(capsys, *longer, "--minutes", "0.02", "--seed", "0")["rounds"] == 1
    # a free first seed, then a held one: it stops there and says so
    held = run_json(capsys, *common, "--minutes", "0.02", "--seed", "20")
    assert held["rounds"] == 1
    assert main(["demos", "generate", "--root", str(tmp_path), "--player", "c", "--time-limit", "2", "--minutes", "0.5",
                 "--seed", "19"]) == 0
    out = capsys.readouterr().out
    assert "recorded 1 round," in out and "stopped before seed 20: the dataset holds that round already" in out
    # seats follow the seeds, so one-round runs appended in turn play both
    ds = load_dataset("playground/tank/c-v0", tmp_path)
    seats = {int(m["seed"]): m["seat"] for m in ds.storage.get_episode_metadata(range(ds.total_episodes))}
    assert seats[19] == 1 and seats[20] == 0
    # --dart and --dart-switch are two disturbances, not one
    assert main([*common, "--minutes", "0.02", "--dart", "0.2", "--dart-switch", "5"]) == 2
    assert "give one" in capsys.readouterr().err


def test_list_counts_minutes_and_opponents(seeded_root, capsys):
    listing = run_json(capsys, "demos", "list", "--root", str(seeded_root), "--json")
    by_id = {d["dataset_id"]: d for d in listing["datasets"]}
    assert set(by_id) == {"playground/tank/tess-v0", "playground/sumo/sam-v0"}
    tank = by_id["playground/tank/tess-v0"]
    assert tank["error"] is None and tank["arena"] == "tank"
    ds = load_dataset("playground/tank/tess-v0", seeded_root)
    assert tank["episodes"] == ds.total_episodes and tank["steps"] == ds.total_steps
    assert set(tank["opponents"]) == {"heuristic:3", "random"}
    assert sum(o["episodes"] for o in tank["opponents"].values()) == tank["episodes"]
    assert tank["minutes"] == pytest.approx(sum(o["minutes"] for o in tank["opponents"].values()))
    assert tank["minutes"] >= 0.3
    assert main(["demos", "list", "--root", str(seeded_root)]) == 0
    text = capsys.readouterr().out
    assert "playground/tank/tess-v0" in text and "heuristic:3" in text and "could not be loaded" not in text


def test_show_prints_metadata_and_a_line_per_episode(seeded_root, capsys):
    shown = run_json(capsys, "demos", "show", "playground/sumo/sam-v0", "--root", str(seeded_root), "--json")
    assert shown["info"]["arena"] == "sumo" and len(shown["episodes_meta"]) == shown["episodes"]
    assert main(["demos", "show", "playground/sumo/sam-v0", "--root", str(seeded_root)]) == 0
    text = capsys.readouterr().out
    assert "features (" in text and "heuristic:3" in text
    assert len([ln for ln in text.splitlines() if " win " in ln or " loss " in ln or " draw " in ln]) == shown["episodes"]


def test_export_npz_and_csv_hold_every_decision(seeded_root, tmp_path, capsys):
    ds = load_dataset("playground/tank/tess-v0", seeded_root)
    eps = list(ds.iterate_episodes())
    npz_path = tmp_path / "out.npz"
    assert main(["demos", "export", "playground/tank/tess-v0", "--root", str(seeded_root), "--format", "npz", "--out", str(npz_path)]) == 0
    z = np.load(npz_path)
    np.testing.assert_array_equal(z["actions"], np.concatenate([e.actions for e in eps]))
    np.testing.assert_array_equal(z["observations"], np.concatenate([e.observations[:-1] for e in eps]))
    np.testing.assert_array_equal(z["next_observations"], np.concatenate([e.observations[1:] for e in eps]))
    assert z["observations"].shape[1] == len(z["feature_names"])
    assert z["info_events"].shape[1:] == eps[0].infos["events"].shape[1:]
    assert list(np.bincount(z["episode"])) == [len(e) for e in eps]
    csv_path = tmp_path / "out.csv"
    assert main(["demos", "export", "playground/tank/tess-v0", "--root", str(seeded_root), "--format", "csv", "--out", str(csv_path)]) == 0
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == ds.total_steps
    assert float(rows[0]["move_x"]) == pytest.approx(float(eps[0].actions[0][0]), abs=1e-5)
    assert "self_x" in rows[0] and "self_hit" in rows[0] and "action_index" in rows[0]
    # the DART noise and the bot-assisted flag, as the npz has them (the dataset was generated with --dart 0.2)
    controls = list(z["control_names"])
    noise = np.array([[float(r[f"dart_noise_{c}"]) for c in controls] for r in rows])
    np.testing.assert_allclose(noise, z["info_dart_noise"], atol=1e-5)
    assert np.abs(noise).max() > 0
    assert [int(r["assisted"]) for r in rows] == [int(x) for x in z["info_assisted"]]


def test_csv_export_of_rounds_recorded_before_the_dart_and_assist_columns_leaves_them_out(seeded_root, tmp_path):
    import h5py

    root = fresh(seeded_root, tmp_path)
    first = root / "playground/tank/tess-v0/data/episodes/episode_000000.hdf5"
    with h5py.File(first, "r+") as f:  # as an older playground wrote it
        del f["infos/assisted"], f["infos/dart_noise"]
    out = tmp_path / "old.csv"
    assert main(["demos", "export", "playground/tank/tess-v0", "--root", str(root), "--format", "csv", "--out", str(out)]) == 0
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == load_dataset("playground/tank/tess-v0", root).total_steps
    assert "assisted" not in rows[0] and not any(k.startswith("dart_noise_") for k in rows[0])
    assert all(None not in r for r in rows)  # no row longer than the header


def test_export_to_a_folder_or_an_unwritable_place_is_a_one_line_error(seeded_root, tmp_path, capsys):
    folder = tmp_path / "exports"
    folder.mkdir()
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    for fmt, out, needle in [("npz", folder, "is a folder"), ("csv", folder, "is a folder"),
                             ("npz", blocker / "x.npz", f"{blocker} is a file, not a folder"),
                             ("csv", blocker / "x.csv", f"{blocker} is a file, not a folder")]:
        assert main(["demos", "export", "playground/tank/tess-v0", "--root", str(seeded_root), "--format", fmt,
                     "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert needle in err and str(out) in err and "Traceback" not in err
    assert list(folder.iterdir()) == [] and blocker.read_text() == ""
    # a good export leaves only the file: the temporary one beside it was renamed
    assert main(["demos", "export", "playground/tank/tess-v0", "--root", str(seeded_root), "--format", "csv",
                 "--out", str(folder / "out.csv")]) == 0
    assert [p.name for p in folder.iterdir()] == ["out.csv"]
    # an existing file is kept unless --force; a link or a device is never written over
    notes = folder / "notes.csv"
    notes.write_text("my notes")
    (folder / "link.csv").symlink_to(notes)
    for out, needle in ((notes, "already exists; give --force"), (folder / "link.csv", "is not a regular file"),
                        (Path("/dev/null"), "is not a regular file")):
        assert main(["demos", "export", "playground/tank/tess-v0", "--root", str(seeded_root), "--format", "csv",
                     "--out", str(out), *(["--force"] if out.name != "notes.csv" else [])]) == 2
        assert needle in capsys.readouterr().err
    assert notes.read_text() == "my notes" and (folder / "link.csv").is_symlink()
    assert main(["demos", "export", "playground/tank/tess-v0", "--root", str(seeded_root), "--format", "csv",
                 "--out", str(notes), "--force"]) == 0
    assert notes.read_text().startswith("episode")


def test_export_makes_the_folders_its_out_names_but_not_for_a_dataset_that_is_not_there(seeded_root, tmp_path):
    missing = tmp_path / "no" / "such"
    assert main(["demos", "export", "playground/tank/nobody-v0", "--root", str(seeded_root), "--format", "csv",
                 "--out", str(missing / "x.csv")]) == 2
    assert not (tmp_path / "no").exists()
    assert main(["demos", "export", "playground/tank/tess-v0", "--root", str(seeded_root), "--format", "csv",
                 "--out", str(missing / "x.csv")]) == 0
    assert (missing / "x.csv").read_text().startswith("episode") and [p.name for p in missing.iterdir()] == ["x.csv"]


def test_a_dataset_mixing_rounds_with_and_without_a_new_info_column_still_exports(seeded_root, tmp_path):
    root = fresh(seeded_root, tmp_path)
    last = sorted((root / "playground" / "tank" / "tess-v0" / "data" / "episodes").glob("episode_*.hdf5"))[-1]
    with h5py.File(last, "r+") as f:  # as an older recorder sharing the dataset wrote it: no infos/assisted
        del f["infos"]["assisted"]
    out = tmp_path / "out.npz"
    assert main(["demos", "export", "playground/tank/tess-v0", "--root", str(root), "--format", "npz", "--out", str(out)]) == 0
    z = np.load(out)
    assert "info_assisted" not in z and "info_takeover" in z


def test_broken_datasets_are_reported_with_path_and_reason_while_others_load(seeded_root, tmp_path, capsys):
    root = fresh(seeded_root, tmp_path)
    good = root / "playground/tank/tess-v0"
    # a truncated file
    shutil.copytree(good, root / "playground/tank/cut-v0")
    cut = root / "playground/tank/cut-v0/data/main_data.hdf5"
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size // 2])
    # a foreign HDF5 file with Minari-looking metadata but nothing of ours
    foreign = root / "playground/tank/foreign-v0/data"
    foreign.mkdir(parents=True)
    with h5py.File(foreign / "main_data.hdf5", "w") as f:
        f.create_dataset("pixels", data=np.zeros((4, 4)))
    (foreign / "metadata.json").write_text(json.dumps({"data_format": "hdf5", "total_episodes": 0, "dataset_id": "x"}))
    # metadata gone
    shutil.copytree(good, root / "playground/tank/nometa-v0")
    (root / "playground/tank/nometa-v0/data/metadata.json").unlink()

    listing = run_json(capsys, "demos", "list", "--root", str(root), "--json")
    by_id = {d["dataset_id"]: d for d in listing["datasets"]}
    assert by_id["playground/tank/tess-v0"]["error"] is None
    assert by_id["playground/sumo/sam-v0"]["error"] is None
    assert str(cut) in by_id["playground/tank/cut-v0"]["error"] and "truncated" in by_id["playground/tank/cut-v0"]["error"]
    assert str(foreign / "metadata.json") in by_id["playground/tank/foreign-v0"]["error"]
    assert "not an Arena Playground dataset" in by_id["playground/tank/foreign-v0"]["error"]
    assert "metadata.json: missing" in by_id["playground/tank/nometa-v0"]["error"]
    assert "demos repair" in by_id["playground/tank/nometa-v0"]["error"]  # its rounds are there: the index can be rebuilt
    assert main(["demos", "list", "--root", str(root)]) == 0
    text = capsys.readouterr().out
    assert "3 could not be loaded" in text and str(cut) in text
    # showing a broken one is a one-line error naming the file
    assert main(["demos", "show", "playground/tank/cut-v0", "--root", str(root)]) == 2
    err = capsys.readouterr().err
    assert str(cut) in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    # the good dataset is untouched by all of this
    assert (root / "playground/tank/tess-v0/data/main_data.hdf5").read_bytes() == (
        seeded_root / "playground/tank/tess-v0/data/main_data.hdf5").read_bytes()


def test_load_demonstrations_checks_the_arena_and_names_the_file(seeded_root, tmp_path):
    demos = load_demonstrations(["playground/tank/tess-v0"], "tank", root=seeded_root)
    ds = load_dataset("playground/tank/tess-v0", seeded_root)
    assert len(demos) == ds.total_episodes
    d = demos[0]
    assert d.observations.shape == (len(d) + 1, 25) and d.step_infos["events"].shape[0] == len(d)
    assert d.metadata["tags"] == [] and d.metadata["arena"] == "tank"
    # by path too: the dataset folder and the HDF5 file itself
    h5 = seeded_root / "playground/tank/tess-v0/data/main_data.hdf5"
    assert len(load_demonstrations([h5.parent.parent, h5], "tank")) == 2 * len(demos)
    sumo_h5 = seeded_root / "playground/sumo/sam-v0/data/main_data.hdf5"
    with pytest.raises(DatasetError) as exc:
        load_demonstrations(["playground/tank/tess-v0", "playground/sumo/sam-v0"], "tank", root=seeded_root)
    assert str(sumo_h5) in str(exc.value) and "arena 'sumo'" in str(exc.value)
    root = fresh(seeded_root, tmp_path)
    cut = root / "playground/tank/tess-v0/data/main_data.hdf5"
    cut.write_bytes(cut.read_bytes()[:2000])
    with pytest.raises(DatasetError) as exc:
        load_demonstrations(["playground/tank/tess-v0"], "tank", root=root)
    assert str(cut) in str(exc.value)
    stray = tmp_path / "lonely.hdf5"
    with h5py.File(stray, "w"):
        pass
    with pytest.raises(DatasetError, match="lonely.hdf5: not a Minari dataset"):
        load_demonstrations([stray], "tank")
    with pytest.raises(DatasetError, match="no such dataset"):
        load_demonstrations(["playground/tank/nobody-v0"], "tank", root=root)


def test_delete_needs_yes_off_a_terminal(seeded_root, tmp_path, capsys, monkeypatch):
    root = fresh(seeded_root, tmp_path)
    monkeypatch.setattr("sys.stdin", open("/dev/null"))
    assert main(["demos", "delete", "playground/sumo/sam-v0", "--root", str(root)]) == 2
    assert "--yes" in capsys.readouterr().err
    assert (root / "playground/sumo/sam-v0").is_dir()
    assert main(["demos", "delete", "playground/sumo/sam-v0", "--root", str(root), "--yes"]) == 0
    assert not (root / "playground/sumo/sam-v0").exists()
    assert [s.dataset_id for s in scan(root)] == ["playground/tank/tess-v0"]
    assert main(["demos", "delete", "playground/sumo/sam-v0", "--root", str(root), "--yes"]) == 2
    assert "no such dataset" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["demos", "generate", "--minutes", "0"], "--minutes"),
        (["demos", "generate", "--dart", "2"], "--dart"),
        (["demos", "generate", "--dart-switch", "-5"], "--dart-switch must be 0 (off) or a positive number"),
        (["demos", "generate", "--teacher", "heuristic:9", "--minutes", "0.01"], "heuristic:1"),
        (["demos", "show", "playground/tank/ghost-v0"], "no such dataset"),
        (["demos", "export", "playground/tank/ghost-v0", "--out", "x.npz"], "no such dataset"),
    ],
)
def test_user_errors_are_one_line(argv, needle, capsys, tmp_path):
    try:
        code = main([*argv, "--root", str(tmp_path)])
    except SystemExit as exit_:  # argparse usage errors
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_empty_root_lists_nothing(tmp_path, capsys, monkeypatch):
    assert run_json(capsys, "demos", "list", "--root", str(tmp_path), "--json")["datasets"] == []
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "fresh"))  # a fresh machine: no default root yet
    assert run_json(capsys, "demos", "list", "--json")["datasets"] == []
    assert main(["demos", "list"]) == 0 and "none yet" in capsys.readouterr().out


def test_list_refuses_a_root_that_is_missing_or_a_file(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    for root, needle in [(tmp_path / "none", "does not exist"), (a_file, "is not a folder")]:
        assert main(["demos", "list", "--root", str(root)]) == 2
        err = capsys.readouterr().err
        assert str(root) in err and needle in err


def test_a_truncated_episode_file_is_named(seeded_root, tmp_path, capsys):
    root = fresh(seeded_root, tmp_path)
    ep = root / "playground/tank/tess-v0/data/episodes/episode_000001.hdf5"
    ep.write_bytes(ep.read_bytes()[:3000])
    by_id = {d["dataset_id"]: d for d in run_json(capsys, "demos", "list", "--root", str(root), "--json")["datasets"]}
    assert by_id["playground/tank/tess-v0"]["error"].startswith(f"{ep}: episode_1 cannot be read")
    assert by_id["playground/sumo/sam-v0"]["error"] is None
    with pytest.raises(DatasetError) as exc:
        load_demonstrations(["playground/tank/tess-v0"], "tank", root=root)
    assert exc.value.path == ep


def _same_rounds(after, expected) -> None:
    assert len(after) == len(expected)
    for a, b in zip(after, expected):
        assert np.array_equal(a.actions, b.actions) and a.metadata["seed"] == b.metadata["seed"]
    assert [d.episode_id for d in after] == list(range(len(after)))


def _tess_with_round_1_truncated(seeded_root, tmp_path):
    """A copy of the tank dataset, its rounds as loaded before, and round 1 cut to 3000 bytes."""
    root = fresh(seeded_root, tmp_path)
    did = "playground/tank/tess-v0"
    data = root / did / "data"
    before = load_demonstrations([did], "tank", root=root)
    ep = data / "episodes/episode_000001.hdf5"
    ep.write_bytes(ep.read_bytes()[:3000])
    return root, did, data, before, ep


def test_show_and_list_of_a_dataset_with_unreadable_rounds_name_the_others_and_say_how_to_repair(
        seeded_root, tmp_path, capsys):
    root, did, data, before, ep = _tess_with_round_1_truncated(seeded_root, tmp_path)
    third = data / "episodes/episode_000003.hdf5"
    third.write_bytes(third.read_bytes()[:3000])
    assert main(["demos", "show", did, "--root", str(root)]) == 2  # still refused: nothing trains on it
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    rows = [ln.split() for ln in lines if re.match(r"^\s+\d+ ", ln)]
    assert [int(r[0]) for r in rows] == list(range(len(before)))  # every round, in order
    assert [int(r[0]) for r in rows if r[1:] == ["cannot", "be", "read"]] == [1, 3]
    kept = [b for b in before if b.episode_id not in (1, 3)]
    assert [int(r[2]) for r in rows if r[1:3] != ["cannot", "be"]] == [len(b) for b in kept]  # their steps
    assert f"{len(kept)} episodes, {sum(len(b) for b in kept)} decisions" in captured.out
    assert f"(2 of {len(before)} rounds cannot be read)" in captured.out
    err = captured.err
    assert f"{ep}: episode_1 cannot be read" in err and "demos repair" in err
    assert f"(and 1 more of its {len(before)} rounds cannot be read)" in err
    assert main(["demos", "list", "--root", str(root)]) == 0
    listed = capsys.readouterr().out
    assert re.search(rf"{did}\s+{len(kept)} readable, 2 not", listed) and f"{ep}: episode_1 cannot be read" in listed
    assert main(["demos", "show", did, "--root", str(root), "--json"]) == 2  # JSON: the error alone, as before
    assert capsys.readouterr().out == ""


def test_repair_sets_a_truncated_round_aside_and_keeps_every_other(seeded_root, tmp_path, capsys):
    root, did, data, before, ep = _tess_with_round_1_truncated(seeded_root, tmp_path)
    assert main(["demos", "show", did, "--root", str(root)]) == 2
    # the error says the way out; under a --root of its own the dataset is named by its folder, since
    # the id alone would send repair to the default root
    assert f"`playground demos repair {root / did}`" in capsys.readouterr().err
    r = run_json(capsys, "demos", "repair", did, "--root", str(root), "--json")
    assert r["changed"] and r["kept"] == len(before) - 1 and r["renumbered"] == len(before) - 2
    assert [m["file"] for m in r["moved"]] == ["episode_000001.hdf5", "episode_000001.replay.npz"]
    assert "truncated" in r["moved"][0]["reason"]
    aside = Path(r["aside"])
    assert aside.parent == data / "broken" and (aside / "episode_000001.hdf5").stat().st_size == 3000  # moved, not deleted
    assert (aside / "episode_000001.replay.npz").exists() and (aside / "metadata.json").exists()  # and the old index
    _same_rounds(load_demonstrations([did], "tank", root=root), [before[0], *before[2:]])
    assert main(["demos", "replay", did, "--root", str(root), "--check", "--episode", "all"]) == 0  # logs moved along
    capsys.readouterr()
    assert run_json(capsys, "demos", "repair", did, "--root", str(root), "--json")["changed"] is False
    # a second damaged round, repaired again: the first one set aside stays as it was
    ep.write_bytes(ep.read_bytes()[:2000])
    r2 = run_json(capsys, "demos", "repair", did, "--root", str(root), "--json")
    assert Path(r2["aside"]) != aside and (aside / "episode_000001.hdf5").stat().st_size == 3000
    # and the dataset takes new rounds after them
    assert main(["demos", "generate", "--arena", "tank", "--minutes", "0.05", "--player", "Tess", "--root", str(root),
                 "--json", "--time-limit", "4"]) == 0
    capsys.readouterr()
    assert len(load_demonstrations([did], "tank", root=root)) > len(before) - 2


def _rewrite(episode: Path, key: str, change) -> None:
    """Replace one array of a round file in place: a file that reads back whole, with damage inside."""
    with h5py.File(episode, "r+") as f:
        value = change(f[key][()])
        del f[key]
        f[key] = value


@pytest.mark.parametrize("key,change,said", [
    ("observations", lambda o: np.concatenate([o, np.zeros((len(o), 3), o.dtype)], axis=1),
     "its observations have shape"),
    ("observations", lambda o: np.where(np.arange(o.size).reshape(o.shape) == 7, np.nan, o).astype(o.dtype),
     "observation 0 has"),
    ("actions", lambda a: np.where(np.arange(a.size).reshape(a.shape) == 4, 50.0, a).astype(a.dtype), "outside ["),
    ("actions", lambda a: a[:10], "observations for 10 actions"),
])
def test_a_round_that_reads_whole_but_does_not_fit_is_named_and_repair_sets_it_aside(
        seeded_root, tmp_path, capsys, key, change, said):
    root = fresh(seeded_root, tmp_path)
    did = "playground/tank/tess-v0"
    before = load_demonstrations([did], "tank", root=root)
    _rewrite(root / did / "data/episodes/episode_000001.hdf5", key, change)
    with pytest.raises(DatasetError, match=rf"episode 1: .*{re.escape(said)}.*demos repair"):
        load_demonstrations([did], "tank", root=root)
    assert main(["train", "tank", "bc", "--demos", did, "--demos-root", str(root), "--out", str(tmp_path / "c.safetensors"),
                 "--no-progress"]) == 2  # (it crashed with exit 70 on a row of another width)
    assert "episode 1: " in capsys.readouterr().err
    r = run_json(capsys, "demos", "repair", did, "--root", str(root), "--json")
    assert r["kept"] == len(before) - 1 and [m["file"] for m in r["moved"]][0] == "episode_000001.hdf5"
    assert said.split()[0] in r["moved"][0]["reason"]
    _same_rounds(load_demonstrations([did], "tank", root=root), [before[0], *before[2:]])


def _cut_log(log: Path) -> None:
    """Keep only the first 10 physics steps of a replay log: it reads, but cannot replay its round."""
    with np.load(log, allow_pickle=False) as z:
        fields = {k: z[k] for k in z.files}
    fields["controls"] = fields["controls"][:10]
    with open(log, "wb") as f:
        np.savez(f, **fields)


@pytest.mark.parametrize("damage", [lambda log: log.write_bytes(b"garbage"), _cut_log])
def test_repair_sets_a_damaged_replay_log_aside_and_keeps_its_round(seeded_root, tmp_path, capsys, damage):
    root = fresh(seeded_root, tmp_path)
    did = "playground/tank/tess-v0"
    before = load_demonstrations([did], "tank", root=root)
    log = root / did / "data/episodes/episode_000002.replay.npz"
    damage(log)
    damaged = log.read_bytes()
    assert main(["demos", "replay", did, "--root", str(root), "--check", "--episode", "2"]) == 1
    capsys.readouterr()
    r = run_json(capsys, "demos", "repair", did, "--root", str(root), "--json")  # (it said "nothing to repair")
    assert r["changed"] and r["kept"] == len(before)
    assert [m["file"] for m in r["moved"]] == ["episode_000002.replay.npz"] and "the round stays" in r["moved"][0]["reason"]
    _same_rounds(load_demonstrations([did], "tank", root=root), before)
    assert (Path(r["aside"]) / "episode_000002.replay.npz").read_bytes() == damaged


def test_repair_reports_a_round_file_already_gone_and_keeps_its_log_apart(seeded_root, tmp_path, capsys):
    root = fresh(seeded_root, tmp_path)
    did = "playground/tank/tess-v0"
    data = root / did / "data"
    before = load_demonstrations([did], "tank", root=root)
    (data / "episodes/episode_000002.hdf5").unlink()
    r = run_json(capsys, "demos", "repair", did, "--root", str(root), "--json")
    assert r["missing"] == [2] and r["kept"] == len(before) - 1
    assert [m["file"] for m in r["moved"]] == ["episode_000002.replay.npz"]  # not overwritten by a renumbered log
    _same_rounds(load_demonstrations([did], "tank", root=root), [*before[:2], *before[3:]])
    assert main(["demos", "replay", did, "--root", str(root), "--check", "--episode", "all"]) == 0  # every log its round's


# two set-asides, then the renumbering: 2 -> 1 (log, round), 3 -> 2, ...; a kill after 3 -> 2's
# log (6) or round (7) leaves names that were a target and then a source again
@pytest.mark.parametrize("kill_at", [4, 6, 7])
def test_a_repair_killed_midway_finishes_on_the_next_run(seeded_root, tmp_path, capsys, monkeypatch, kill_at):
    import playground.dataset_repair as dr

    root, did, data, before, _ = _tess_with_round_1_truncated(seeded_root, tmp_path)
    real, calls = dr.os.rename, []

    def killed_at_a_rename(src, dst):
        calls.append(src)
        if len(calls) == kill_at:
            raise KeyboardInterrupt
        real(src, dst)

    monkeypatch.setattr(dr.os, "rename", killed_at_a_rename)
    with pytest.raises(KeyboardInterrupt):
        dr.repair(root / did)
    monkeypatch.setattr(dr.os, "rename", real)
    assert (data / dr.JOURNAL).exists()  # the plan is on disk
    r = run_json(capsys, "demos", "repair", did, "--root", str(root), "--json")
    assert not (data / dr.JOURNAL).exists() and r["kept"] == len(before) - 1
    assert r["missing"] == [] and r["adopted"] == []  # the killed run's plan, not the old links, is the reference
    # what the killed run set aside is reported, with the folder it is in (and the old index beside it)
    assert r["resumed"] and [m["file"] for m in r["moved"]] == ["episode_000001.hdf5", "episode_000001.replay.npz"]
    aside = Path(r["aside"])
    assert sorted(p.name for p in aside.iterdir()) == sorted(["episode_000001.hdf5", "episode_000001.replay.npz",
                                                               "main_data.hdf5", "metadata.json"])
    assert list((data / dr.BROKEN).iterdir()) == [aside]  # one folder for the repair, killed or not
    # killed after it wrote the counts, before it removed its plan: the next run just clears the plan
    (data / dr.JOURNAL).write_text(json.dumps({"renames": [], "ids": [], "kept": r["kept"], "moved": [], "aside": None}))
    again = run_json(capsys, "demos", "repair", did, "--root", str(root), "--json")
    assert again["resumed"] and again["kept"] == r["kept"] and not (data / dr.JOURNAL).exists()
    _same_rounds(load_demonstrations([did], "tank", root=root), [before[0], *before[2:]])
    assert main(["demos", "replay", did, "--root", str(root), "--check", "--episode", "all"]) == 0
    capsys.readouterr()


def test_repair_reads_every_array_of_a_round_not_just_the_first(seeded_root, tmp_path, capsys):
    root = fresh(seeded_root, tmp_path)
    did = "playground/tank/tess-v0"
    ep = root / did / "data" / "episodes" / "episode_000002.hdf5"
    with h5py.File(ep, "r") as f:  # the object header of the last array in infos/
        names = []
        f["infos"].visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        addr = h5py.h5o.get_info(f["infos"][names[-1]].id).addr
    raw = bytearray(ep.read_bytes())
    raw[addr:addr + 64] = b"\xa5" * 64
    ep.write_bytes(bytes(raw))
    r = run_json(capsys, "demos", "repair", did, "--root", str(root), "--json")
    assert [m["file"] for m in r["moved"]][:1] == ["episode_000002.hdf5"], r


def test_repair_refuses_a_layout_it_did_not_write(seeded_root, tmp_path, capsys):
    """Episodes stored inside main_data.hdf5 (how Minari's own collector writes) load fine;
    rebuilding links from episodes/ would drop them all, so repair leaves such a dataset alone."""
    root = fresh(seeded_root, tmp_path)
    data = root / "playground/sumo/sam-v0/data"
    with h5py.File(data / "main_data.hdf5", "w") as f:
        f.create_group("episode_0")
    image = (data / "main_data.hdf5").read_bytes()
    assert main(["demos", "repair", "playground/sumo/sam-v0", "--root", str(root)]) == 2
    assert "stored in main_data.hdf5 itself" in capsys.readouterr().err
    assert (data / "main_data.hdf5").read_bytes() == image and not (data / "broken").exists()


def test_generate_into_a_dataset_with_a_damaged_round_asks_for_a_repair_or_a_seed(seeded_root, tmp_path, capsys):
    root = fresh(seeded_root, tmp_path)
    ep = root / "playground/tank/tess-v0/data/episodes/episode_000000.hdf5"
    ep.write_bytes(ep.read_bytes()[:3000])
    files = sorted(p.name for p in ep.parent.iterdir())
    # its seeds cannot be read: counting from 0 would record copies of the rounds it holds
    assert main(["demos", "generate", "--arena", "tank", "--minutes", "0.02", "--player", "Tess", "--root", str(root),
                 "--time-limit", "2"]) == 2
    err = capsys.readouterr().err
    assert "so new rounds could copy old ones: run `playground demos repair playground/tank/tess-v0` first" in err
    assert sorted(p.name for p in ep.parent.iterdir()) == files  # nothing recorded, nothing touched
    assert main(["demos", "generate", "--arena", "tank", "--minutes", "0.02", "--player", "Tess", "--root", str(root),
                 "--json", "--time-limit", "2", "--seed", "500"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["rounds"] >= 1
    assert "warning: the dataset does not load" in err and f"demos repair {root / 'playground/tank/tess-v0'}`" in err


def test_repair_rebuilds_lost_links_and_a_lost_metadata_file(seeded_root, tmp_path, capsys):
    root = fresh(seeded_root, tmp_path)
    did = "playground/sumo/sam-v0"
    data = root / did / "data"
    n = len(load_demonstrations([did], "sumo", root=root))
    (data / "main_data.hdf5").unlink()  # gone: the listing says the round files can rebuild it
    with pytest.raises(DatasetError, match=r"main_data.hdf5: missing; its round files are still there, and "
                                           r"`playground demos repair .*` writes it anew"):
        load_demonstrations([did], "sumo", root=root)
    (data / "main_data.hdf5").write_bytes(b"not hdf5")
    assert main(["demos", "repair", did, "--root", str(root)]) == 0
    assert f"kept {n} rounds" in capsys.readouterr().out
    assert len(load_demonstrations([did], "sumo", root=root)) == n
    original = json.loads((data / "metadata.json").read_text())
    (data / "metadata.json").write_text(json.dumps(original)[:50])  # cut short
    r = run_json(capsys, "demos", "repair", did, "--root", str(root), "--json")
    assert r["rebuilt_metadata"] and r["kept"] == n
    assert json.loads((data / "metadata.json").read_text()) == original  # as the recorder wrote it
    assert (Path(r["aside"]) / "metadata.json").read_text() == json.dumps(original)[:50]  # the damaged one kept
    assert len(load_demonstrations([did], "sumo", root=root)) == n
    (data / "metadata.json").unlink()  # gone altogether: the same from the rounds
    assert run_json(capsys, "demos", "repair", did, "--root", str(root), "--json")["rebuilt_metadata"]
    assert json.loads((data / "metadata.json").read_text()) == original

    # rounds of another arena version: the feature names cannot come from this one, so it is refused
    import h5py

    (data / "metadata.json").write_text("{")
    for f in sorted((data / "episodes").glob("episode_*.hdf5")):
        with h5py.File(f, "r+") as h5:
            h5.attrs["arena_version"] = 99
    assert main(["demos", "repair", did, "--root", str(root)]) == 2
    err = capsys.readouterr().err
    assert "recorded with sumo v99" in err and "restore metadata.json from a copy" in err
    assert (data / "metadata.json").read_text() == "{"  # left as it was


def test_delete_refuses_anything_but_a_dataset_folder_inside_the_root(seeded_root, tmp_path, capsys):
    root = fresh(seeded_root, tmp_path)
    outside = tmp_path / "x"
    (outside / "data").mkdir(parents=True)
    precious = outside / "precious.txt"
    precious.write_text("keep me")
    h5 = root / "playground/tank/tess-v0/data/main_data.hdf5"
    cases = [
        (str(precious), "not inside the datasets root"),
        (str(outside), "not inside the datasets root"),
        ("../../..", "not inside the datasets root"),
        ("playground/tank/tess-v0/data/main_data.hdf5", "inside dataset playground/tank/tess-v0"),
        ("playground/tank", "not a dataset folder"),
    ]
    for target, needle in cases:
        assert main(["demos", "delete", target, "--root", str(root), "--yes"]) == 2, target
        err = capsys.readouterr().err
        assert needle in err and "playground demos list" in err, err
    assert precious.read_text() == "keep me" and (outside / "data").is_dir() and h5.is_file()
    assert {s.dataset_id for s in scan(root)} == {"playground/tank/tess-v0", "playground/sumo/sam-v0"}


def test_the_repair_hint_names_a_dataset_by_id_only_under_the_default_root(tmp_path):
    from playground.demos import repair_hint
    from playground.recorder import resolve_root

    did = "playground/tank/tess-v0"
    assert f"`playground demos repair {did}`" in repair_hint(did, resolve_root(None) / did / "data")
    assert f"`playground demos repair {tmp_path / did}`" in repair_hint(did, tmp_path / did / "data")


def test_hand_edited_metadata_is_reported_not_an_internal_error(seeded_root, tmp_path, capsys):
    root = fresh(seeded_root, tmp_path)
    did = "playground/tank/tess-v0"
    ep = root / did / "data" / "episodes" / "episode_000002.hdf5"
    with h5py.File(ep, "r+") as f:
        f.attrs["duration_s"] = "abc"
    meta_file = root / "playground/sumo/sam-v0/data/metadata.json"
    meta = json.loads(meta_file.read_text())
    meta["playground"]["feature_names"] = None
    meta_file.write_text(json.dumps(meta))
    listing = run_json(capsys, "demos", "list", "--root", str(root), "--json")
    errors = {d["dataset_id"]: d["error"] for d in listing["datasets"]}
    assert "episode_2's duration_s is 'abc', not a number" in errors[did]
    assert "its playground.feature_names is 'None', not a list of names" in errors["playground/sumo/sam-v0"]
    for argv in (["show", did], ["export", did, "--out", str(tmp_path / "x.csv"), "--format", "csv"],
                 ["show", "playground/sumo/sam-v0"]):
        assert main(["demos", *argv, "--root", str(root)]) == 2
        err = capsys.readouterr().err
        assert "not a" in err and "Traceback" not in err


def test_a_link_back_up_the_tree_lists_each_dataset_once(seeded_root, tmp_path, capsys):
    root = fresh(seeded_root, tmp_path)
    (root / "playground" / "loop").symlink_to(root, target_is_directory=True)
    listing = run_json(capsys, "demos", "list", "--root", str(root), "--json")
    ids = [d["dataset_id"] for d in listing["datasets"]]
    assert sorted(ids) == ["playground/sumo/sam-v0", "playground/tank/tess-v0"], ids


def test_the_root_may_come_before_the_action_or_after_it(seeded_root, capsys):
    before = run_json(capsys, "demos", "--root", str(seeded_root), "list", "--json")
    after = run_json(capsys, "demos", "list", "--root", str(seeded_root), "--json")
    assert before == after and before["root"] == str(seeded_root) and len(before["datasets"]) == 2



def test_dart_switch_swaps_control_to_random_actions_and_back_while_the_teacher_is_recorded(tmp_path, capsys):
    """Seed 002_'s DART variant: the teacher drives for S seconds, random actions for the next
    S; the recording holds the teacher's own controls throughout, the replay log what ran."""
    r = run_json(capsys, "demos", "generate", "--root", str(tmp_path), "--arena", "soccer", "--player", "sw",
                 "--minutes", "0.1", "--time-limit", "6", "--dart-switch", "1", "--seed", "3", "--json")
    ds = load_dataset(r["dataset_id"], tmp_path)
    [meta] = list(ds.storage.get_episode_metadata([0]))
    assert meta["extra"]["dart_switch"] == 1.0
    [ep] = list(ds.iterate_episodes())
    noise = np.abs(ep.infos["dart_noise"][1:]).sum(axis=1)  # (the first info is the reset's)
    spell = (np.arange(len(noise)) * 2 // 60) % 2 == 1  # a decision every 2 physics steps at 60 Hz: 30 a second
    assert noise[~spell].max() == 0.0  # the teacher's spells run its own controls
    assert (noise[spell] > 0).mean() > 0.5  # random rows mostly differ from what it would do
    executed = ep.actions[: len(noise)] + ep.infos["dart_noise"][1:]  # (recorded clean + noise = what ran)
    spell_rows = executed[spell]
    changes = (np.abs(np.diff(spell_rows, axis=0)).sum(axis=1) > 0).sum()
    assert changes <= 2 * spell.sum() / 15 + 4  # each random row held 0.5 s (15 decisions), not redrawn each one
    assert main(["demos", "replay", r["dataset_id"], "--root", str(tmp_path), "--check", "--episode", "all"]) == 0


def test_a_player_name_the_dataset_cannot_keep_is_said_and_a_near_miss_is_suggested(tmp_path, capsys):
    assert main(["demos", "generate", "--root", str(tmp_path), "--arena", "tank", "--player", "d0.5",
                 "--minutes", "0.02"]) == 0
    assert "--player 'd0.5' is stored as 'playground/tank/d0-5-v0'" in capsys.readouterr().err
    assert main(["train", "tank", "bc", "--demos", "playground/tank/d0.5-v0", "--demos-root", str(tmp_path),
                 "--out", str(tmp_path / "x.safetensors")]) == 2
    assert "did you mean 'playground/tank/d0-5-v0'?" in capsys.readouterr().err


def test_replay_gif_films_a_recorded_round_from_its_log(tmp_path, capsys):
    from PIL import Image

    from playground.replay import open_round

    r = run_json(capsys, "demos", "generate", "--root", str(tmp_path), "--arena", "tank", "--player", "film",
                 "--minutes", "0.05", "--time-limit", "3", "--seed", "4", "--json")
    gif = tmp_path / "round.gif"
    assert main(["demos", "replay", r["dataset_id"], "--root", str(tmp_path), "--episode", "0", "--gif", str(gif),
                 "--gif-size", "96"]) == 0
    assert f"pictures written to {gif}" in capsys.readouterr().out
    steps = open_round(r["dataset_id"], 0, tmp_path).log.steps
    with Image.open(gif) as im:
        assert max(im.size) == 96 and im.n_frames == steps // 4 + 1 + (steps % 4 != 0)
    assert main(["demos", "replay", r["dataset_id"], "--root", str(tmp_path), "--gif", str(gif), "--check"]) == 2
    assert "--gif and --check" in capsys.readouterr().err
    assert main(["demos", "replay", r["dataset_id"], "--root", str(tmp_path), "--gif", str(tmp_path / "x.png")]) == 2
    assert "ending in .gif" in capsys.readouterr().err


def test_replay_check_names_what_the_arenas_score_counts(tmp_path, capsys):
    """Tank's score is health left: "won 3-0" read as three hits to none, so the line says so."""
    assert main(["demos", "generate", "--root", str(tmp_path), "--arena", "tank", "--player", "hc",
                 "--minutes", "0.05", "--seed", "1"]) == 0
    capsys.readouterr()
    assert main(["demos", "replay", "playground/tank/hc-v0", "--root", str(tmp_path), "--check"]) == 0
    line = capsys.readouterr().out
    assert re.search(r"the player \(seat \d\) (won|lost|drew) \(health left \d : \d\): matches the recording", line), line


def test_a_ctrl_c_in_generate_says_the_finished_rounds_are_kept(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    root = tmp_path / "root"
    episodes = root / "playground/tank/ctrlc-v0/data/episodes"
    p = subprocess.Popen([sys.executable, "-m", "playground", "demos", "generate", "--arena", "tank", "--minutes", "30",
                          "--player", "ctrlc", "--root", str(root), "--time-limit", "3"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         cwd=Path(__file__).resolve().parents[2])
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(list(episodes.glob("episode_*.hdf5"))) < 2:
            time.sleep(0.1)
        assert len(list(episodes.glob("episode_*.hdf5"))) >= 2, "no rounds recorded in time"
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    held = summary("playground/tank/ctrlc-v0", root).episodes
    assert p.returncode == 130 and held >= 2
    assert f"interrupted; the rounds finished before it are kept (playground/tank/ctrlc-v0 holds {held} rounds)" in err, err


def test_a_second_generate_into_a_dataset_another_is_recording_into_is_refused(tmp_path, capsys):
    # both read the seeds held before either wrote, so both recorded the same seeds: copies
    import subprocess
    import sys

    root = tmp_path / "demos"
    holder = subprocess.Popen(  # a generate still recording into race's dataset
        [sys.executable, "-c", "import sys, time; from playground.recorder import Recorder; "
         "from playground.dataset_files import sole_generator\n"
         "with sole_generator(Recorder(sys.argv[1], 'tank', 'race', durable=False).path):\n"
         "    print('recording', flush=True); time.sleep(60)", str(root)], stdout=subprocess.PIPE, text=True)
    argv = ["demos", "--root", str(root), "generate", "--arena", "tank", "--minutes", "0.05", "--player", "race"]
    try:
        assert holder.stdout.readline().strip() == "recording"
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"another `playground demos generate` (pid {holder.pid}) is recording into" in err, err
        assert "give --player NAME for a dataset of its own" in err and "Traceback" not in err
        assert main([*argv[:-1], "racer"]) == 0  # another dataset is free meanwhile
    finally:
        holder.kill()
        holder.wait()
    capsys.readouterr()
    assert main(argv) == 0  # its lock went with its process
    assert "recorded" in capsys.readouterr().out


def test_export_takes_its_format_from_the_out_ending_and_refuses_one_that_contradicts_it(seeded_root, tmp_path, capsys):
    # `--out y.csv` wrote y.csv.npz; `--format csv --out x.npz` wrote csv text that no npz reader loads
    base = ["demos", "export", "playground/tank/tess-v0", "--root", str(seeded_root)]
    assert main([*base, "--out", str(tmp_path / "y.csv")]) == 0
    assert (tmp_path / "y.csv").read_text().startswith("episode") and not (tmp_path / "y.csv.npz").exists()
    assert main([*base, "--out", str(tmp_path / "z")]) == 0 and (tmp_path / "z.npz").is_file()  # npz by default
    for fmt, out in (("csv", "x.npz"), ("npz", "x.CSV")):
        assert main([*base, "--format", fmt, "--out", str(tmp_path / out)]) == 2
        err = capsys.readouterr().err
        assert f"but --format is {fmt}" in err and "Traceback" not in err, err
        assert not (tmp_path / out).exists()


def test_generate_says_when_it_appends_rounds_of_another_length_than_those_held(tmp_path, capsys):
    root = str(tmp_path / "demos")
    base = ["demos", "--root", root, "generate", "--arena", "tank", "--player", "mix"]
    assert main([*base, "--minutes", "0.05"]) == 0
    assert "note:" not in capsys.readouterr().out  # a new dataset: nothing to mix
    assert main([*base, "--minutes", "0.02", "--time-limit", "2"]) == 0
    out = capsys.readouterr().out
    assert "note: the dataset also holds rounds with a time limit of 60 s, these 2 s: training on it mixes them" in out
    assert main([*base, "--minutes", "0.02", "--time-limit", "2"]) == 0
    assert "60 s, these 2 s" in capsys.readouterr().out  # (still: the 60 s rounds are there)
