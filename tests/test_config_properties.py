"""Property test (hypothesis) of the config validator (swarmctl/config/): any
`--set key=value` on a real config, any value at any field, gives a validated
config or ONE ConfigError line naming the file (what the CLI prints as
`swarmctl: error: ...`, exit 2) — never another exception."""
from pathlib import Path

import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from swarmctl import config

REPO = Path(__file__).resolve().parents[1]
SOURCE = str(REPO / "configs/paper-6dof.yaml")
TREE = yaml.safe_load(Path(SOURCE).read_text())


def _leaves(tree, prefix=""):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _leaves(v, f"{prefix}{k}.")
    elif isinstance(tree, list):
        for k, v in enumerate(tree):
            yield from _leaves(v, f"{prefix}{k}.")
    if prefix:
        yield prefix[:-1]


KEYS = sorted(set(_leaves({k: v for k, v in TREE.items() if k != "cases"})))
yaml_text = st.one_of(
    st.sampled_from([".nan", ".inf", "-.inf", "-1", "0", "1e400", "null", "[]", "{}", "[1, 2]",
                     "[1, .nan, 3]", "yes", "''", "[[1]]", "{a: 1}", "'x'", "1e-300", "-0.0",
                     ": bad", "[1, 2", "\"unterminated"]),
    st.integers(-10**6, 10**6).map(str),
    st.floats().map(repr),
    st.text(max_size=12))


@settings(deadline=None, max_examples=150, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.one_of(st.sampled_from(KEYS),
                                    st.text("abcxyz._0123", min_size=1, max_size=12)),
                          yaml_text), min_size=1, max_size=3))
# found by this test in CI: a section set to a number, then a field below it (a traceback)
@example(sets=[("vehicles", ".nan"), ("vehicles.0.id", ".nan")])
@example(sets=[("vehicles", ".nan")])
def test_any_override_validates_or_is_one_config_error_line(sets):
    overrides = [f"{k}={v}" for k, v in sets]
    try:
        cfg = config.from_tree(TREE, SOURCE, overrides=overrides)
    except config.ConfigError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg, msg
        assert msg.startswith((SOURCE, "--set")), msg         # names where it came from
    else:
        assert cfg.vehicles                                     # a usable config
