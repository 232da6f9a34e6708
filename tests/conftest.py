import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from rnmujoco.params import default_params  # noqa: E402


@pytest.fixture(scope="session")
def params():
    return default_params()


@pytest.fixture(scope="session")
def published_params():
    """The published forms with their tuned gains (params/as-published.toml)."""
    from pathlib import Path

    from rnmujoco.params import load_params
    return load_params(Path(__file__).resolve().parents[1] / "params" / "as-published.toml")


@pytest.fixture
def compare_error_line(tmp_path, capsys):
    """Run ``rnmujoco compare --case square`` with a parameters file of the given TOML text;
    assert exit 2 and return the one error line."""
    from rnmujoco.cli import main

    def run(toml_text: str) -> str:
        f = tmp_path / "params.toml"
        f.write_text(toml_text)
        assert main(["compare", "--case", "square", "--params", str(f), "--out",
                     str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err
        return err[0]
    return run


#: the training runs' length under ``short_training`` [s]
SHORT_TRAINING_S = 3.0


@pytest.fixture(scope="module")
def short_training():
    """Tuning's training runs cut to their first few seconds, in this process and in worker
    processes forked from it (not on a Dask cluster): the tests of the tuning machinery
    (seeds, budgets, restarts, workers) at a fraction of the cost of whole cases."""
    from rnmujoco.experiments import tuning
    from rnmujoco.simulation.scenarios import first_seconds
    full = tuning.run_scenarios

    def short(run, params, seed):
        return {k: first_seconds(sc, SHORT_TRAINING_S) for k, sc in full(run, params,
                                                                          seed).items()}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(tuning, "run_scenarios", short)
        yield


#: module-scoped fixtures that cost seconds to build (a compare, a video, a tuning run, ...)
SHARED_MODULE_FIXTURES = {"compare_all", "video", "local", "results", "serial_restarts",
                          "arc_runs", "record", "floor", "bench_pid", "held", "square_folder",
                          "plan", "arm"}


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (make test: --dist loadgroup), the tests of a module that share one
    of its costly module fixtures run in one worker, so the fixture is built once, not once
    per worker that happens to get one of them."""
    for item in items:
        if SHARED_MODULE_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))


def _default_sigint():
    """In the child, Ctrl-C as a terminal gives it: a shell without job control starts
    background jobs with SIGINT ignored, and an ignored signal stays ignored through exec."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def default_sigint():
    """``preexec_fn`` for a Ctrl-C test's child process: SIGINT at its default."""
    return _default_sigint
