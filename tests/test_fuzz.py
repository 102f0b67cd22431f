"""A seeded slice of the fuzz suite (benchmarks/fuzzing.py): every reader, given damaged files, reads
them or gives a one-line error naming the file; never a traceback or a hang.
``benchmarks/fuzz.py`` runs the same property over >= 10,000 inputs."""

from __future__ import annotations

import pytest

pytest.importorskip("hypothesis")
from fuzzing import READERS, Context, check, inputs, make_seeds  # noqa: E402
from hypothesis import HealthCheck, given, seed, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@pytest.fixture(scope="module")
def ctx(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    return Context(folder, make_seeds(folder))


@pytest.mark.parametrize("kind", list(READERS))
def test_the_seeds_are_read(ctx, kind):
    """The undamaged seed files are valid, so the damage is what the readers are tested on."""
    from fuzzing import read

    path = ctx.folder / f"valid{READERS[kind]}"
    path.write_bytes(ctx.seeds[kind])
    read(kind, path, ctx)


@pytest.mark.parametrize("kind", list(READERS))
def test_damaged_files_are_one_line_errors(ctx, kind):
    @seed(29)
    @settings(max_examples=25, deadline=None, database=None, derandomize=False,
              suppress_health_check=list(HealthCheck))
    @given(data=st.data())
    def run(data):
        check(kind, data.draw(inputs(kind, ctx.seeds)), ctx)

    run()
