"""The CLI's argument checkers: what they accept and the message for what they refuse."""

from __future__ import annotations

import argparse

import pytest

from playground import argtypes


def test_markov_levels_go_fine_to_coarse():
    assert argtypes.markov_levels("5:3,4:2,1:0") == ((5, 3), (4, 2), (1, 0))
    assert argtypes.markov_levels("3:2,3:1,2:1") == ((3, 2), (3, 1), (2, 1))  # one of the two may stay
    for text, said in (("1:1,5:3", "5:3 after 1:1 breaks that"), ("3:2,3:2", "no level twice"),
                       ("4:1,3:2", "3:2 after 4:1"), ("9:1", "bits 0..8"), ("3-2", "BITS:HISTORY")):
        with pytest.raises(argparse.ArgumentTypeError, match=said):
            argtypes.markov_levels(text)


def test_weight_is_a_finite_non_negative_number():
    assert argtypes.weight("0") == 0.0 and argtypes.weight("2.5") == 2.5
    for text in ("-1", "inf", "nan", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            argtypes.weight(text)
