"""A dataset that cannot be found says why and how to name it, on real datasets in tmp_path:
a datasets root that does not exist or is empty, a folder that holds no dataset, an id the root
lacks (with what it holds), and an id under another root than the one given."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from playground.cli import main
from playground.recorder import default_root

GAMEDEV = "playground/soccer/gamedev-v0"
ALICE = "playground/soccer/alice-v0"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    """A root as `serve --demos-root` leaves it: two soccer players' datasets."""
    root = tmp_path_factory.mktemp("demos")
    for player in ("gamedev", "alice"):
        assert main(["demos", "generate", "--arena", "soccer", "--minutes", "0.02", "--time-limit", "3",
                     "--player", player, "--root", str(root)]) == 0
    return root


@pytest.fixture
def own_default(tmp_path, monkeypatch) -> Path:
    """A default root of this test's own (absent until a test makes it)."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    return default_root()


def error_of(capsys, argv: list[str]) -> str:
    assert main(argv) == 2, argv
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def train(tmp_path, *demos_args: str) -> list[str]:
    return ["train", "soccer", "bc", "--demos", *demos_args, "--out", str(tmp_path / "x.safetensors")]


def test_a_missing_root_says_it_does_not_exist(recorded, own_default, tmp_path, capsys):
    for argv in (train(tmp_path, GAMEDEV), ["demos", "show", GAMEDEV]):  # the default root, not made yet
        err = error_of(capsys, argv)
        assert f"the default datasets root {own_default} does not exist" in err, err
        assert "give --demos-root with the folder `serve --demos-root` recorded into" in err, err
    nope = tmp_path / "nope"
    for argv in (train(tmp_path, GAMEDEV, "--demos-root", str(nope)), ["demos", "show", GAMEDEV, "--root", str(nope)],
                 ["eval", "soccer", "random", "heuristic:1", "--games", "2", "--no-db", "--style", GAMEDEV,
                  "--demos-root", str(nope)]):
        err = error_of(capsys, argv)
        assert f"{GAMEDEV}: no such dataset: the datasets root {nope} does not exist (give --demos-root" in err, err


def test_an_existing_folder_without_a_dataset_says_so(recorded, own_default, tmp_path, capsys):
    empty = tmp_path / "emptydir"
    empty.mkdir()
    err = error_of(capsys, train(tmp_path, str(empty)))
    assert f"{empty}: holds no dataset (a recorded dataset is a folder with data/metadata.json in it)" in err, err
    assert "no such dataset" not in err
    # the root itself, or an arena's folder in it: the datasets it holds are named
    err = error_of(capsys, train(tmp_path, str(recorded)))
    assert f"{recorded}: a datasets root, not one dataset: give an id under it with --demos-root {recorded}" in err
    assert ALICE in err and GAMEDEV in err
    err = error_of(capsys, train(tmp_path, str(recorded / "playground/soccer")))
    assert f"a folder of datasets, not one dataset: give one of {recorded / ALICE}, {recorded / GAMEDEV}" in err, err


def test_an_empty_root_says_it_holds_no_datasets(recorded, own_default, tmp_path, capsys):
    empty = tmp_path / "emptyroot"
    empty.mkdir()
    err = error_of(capsys, train(tmp_path, GAMEDEV, "--demos-root", str(empty)))
    assert f"no such dataset: the datasets root {empty} holds no datasets; if `serve --demos-root DIR` recorded it " \
           "elsewhere, --demos-root DIR picks that folder" in err, err
    # a folder inside the root given as the root
    err = error_of(capsys, train(tmp_path, GAMEDEV, "--demos-root", str(recorded / "playground")))
    assert f"the datasets root {recorded / 'playground'} holds no datasets; {GAMEDEV} is under {recorded} " \
           f"(give --demos-root {recorded})" in err, err


def test_an_id_the_root_lacks_lists_what_it_holds(recorded, own_default, tmp_path, capsys):
    err = error_of(capsys, train(tmp_path, "playground/soccer/bob-v0", "--demos-root", str(recorded)))
    assert f"no such dataset (looked for an id under {recorded}, which holds {ALICE}, {GAMEDEV}); " \
           "if `serve --demos-root DIR` recorded it elsewhere, --demos-root DIR picks that folder" in err, err
    assert "did you mean" not in err  # bob is no typo of alice, although the two ids share most letters
    err = error_of(capsys, train(tmp_path, "playground/soccer/gamdev-v0", "--demos-root", str(recorded)))
    assert f"which holds {ALICE}, {GAMEDEV}); did you mean '{GAMEDEV}'?" in err, err
    # the default root holds another player's dataset only: after `serve --demos-root`, train without it
    shutil.copytree(recorded / ALICE, own_default / ALICE)
    err = error_of(capsys, train(tmp_path, GAMEDEV))
    assert f"(looked for an id under {own_default}, which holds {ALICE}); if `serve --demos-root DIR` recorded it" in err


def test_an_id_under_another_root_says_where_it_is(recorded, own_default, tmp_path, capsys):
    shutil.copytree(recorded / GAMEDEV, own_default / GAMEDEV)
    nope, empty = tmp_path / "nope", tmp_path / "emptyroot"
    empty.mkdir()
    for root, what in ((nope, "does not exist"), (empty, "holds no datasets")):
        err = error_of(capsys, train(tmp_path, GAMEDEV, "--demos-root", str(root)))
        assert f"the datasets root {root} {what}; {GAMEDEV} is under the default root {own_default} " \
               "(leave out --demos-root)" in err, err


def test_a_path_that_is_not_there_suggests_the_dataset_folder_beside_it(recorded, own_default, tmp_path, capsys):
    typo = recorded / "playground/soccer/gamdev-v0"
    err = error_of(capsys, train(tmp_path, str(typo)))
    assert f"{typo}: no such dataset: no such file or folder; did you mean '{recorded / GAMEDEV}'?" in err, err
    gone = tmp_path / "gone" / "x"
    err = error_of(capsys, train(tmp_path, str(gone)))
    assert f"{gone}: no such dataset: the folder {gone.parent} does not exist" in err, err
