import pytest

from agents.specs import PolicySpecError, builtin_specs, make_policy


def test_builtin_specs_parse():
    for spec in builtin_specs():
        assert make_policy(spec, "tank").spec == spec


@pytest.mark.parametrize("bad", ["", "heuristic:0", "heuristic:9", "heuristic:x", "random:3", "nope"])
def test_bad_specs_list_the_valid_ones(bad):
    with pytest.raises(PolicySpecError) as err:
        make_policy(bad, "tank")
    assert "heuristic" in str(err.value)
