"""The fuzzing properties of qvs_nav.eval.fuzz, a short derandomized share of each (`qvs-nav
fuzz --minutes N` runs the same ones longer): generated messages to every node callback and
service, generated observations to the navigator, mutated memories, scenes, experiments files
and bags to their loaders."""

import pytest

from qvs_nav.eval import fuzz

EXAMPLES = 25  # per property: about half a second each on this machine


@pytest.fixture(scope="module")
def env(planar_memory, tmp_path_factory):
    root, _ = planar_memory
    environment = fuzz.FuzzEnv(root, tmp_path_factory.mktemp("fuzz"))
    yield environment
    environment.close()


@pytest.mark.parametrize("prop", fuzz.PROPERTIES, ids=[p.name for p in fuzz.PROPERTIES])
def test_no_generated_input_breaks_the_property(env, prop):
    assert fuzz.run_property(prop, env, EXAMPLES, derandomize=True) == EXAMPLES


def test_a_broken_check_is_found_and_reported():
    """The runner can fail: a property whose check rejects some inputs is reported as failing
    with the case that broke it."""
    from hypothesis import strategies as st

    def check(_, value):
        assert value < 50, f"{value} is not under 50"

    with pytest.raises(AssertionError, match="is not under 50"):
        fuzz.run_property(
            fuzz.Property("demo", lambda _: st.integers(0, 100), check),
            None,
            200,
            derandomize=True,
        )
