"""tests/machine.py's rule for real-time checks: run once more only for what the
machine caused, in a fresh folder, and never quietly."""

from __future__ import annotations

import pytest

from twin.plants.start import StartError

from .machine import RealTimeRetry, TimingError, real_time, timing


def test_a_failure_of_figures_on_a_quiet_machine_fails_at_once():
    calls = []

    def check():
        calls.append(1)
        assert 0.31 <= 0.3, "D_part over its bound"

    with pytest.raises(AssertionError, match="D_part over its bound"):
        real_time(check)
    assert len(calls) == 1  # not run again: nothing of the machine's to blame


def test_a_timing_failure_is_run_once_more_in_a_fresh_folder_and_said(request):
    folders = []

    def check(folder):
        folders.append(folder)
        timing(len(folders) > 1, "a period missed: the command went out 9 ms late")
        return "passed"

    with pytest.warns(RealTimeRetry, match="a period missed"):
        assert real_time(check) == "passed"
    assert len(folders) == 2 and folders[0] != folders[1]
    assert folders[0].is_dir() and folders[1].is_dir() and not any(folders[1].iterdir())
    said = [v for k, v in request.node.user_properties if k == "real_time_retry"]
    assert len(said) == 1 and "fresh folder" in said[0]


def test_a_timing_failure_twice_on_a_quiet_machine_fails_and_is_not_skipped():
    def check():
        raise TimingError("a reply late")

    with pytest.warns(RealTimeRetry), pytest.raises(TimingError, match="a reply late"):
        real_time(check)


def test_a_start_the_controller_stopped_is_the_machine_s_timing():
    tries = []

    def check():
        tries.append(1)
        if len(tries) == 1:
            raise StartError("while bringing the cell to the start: the controller missed 3")

    with pytest.warns(RealTimeRetry, match="timing failure"):
        real_time(check)
    assert len(tries) == 2


def test_a_retry_in_the_suite_is_shown_and_the_test_goes_on(request):
    """Under the suite's own warning filters (every warning an error, pyproject.toml),
    a retry is a warning that is shown, not an error that fails the test it saves."""
    tries = []

    def check():
        tries.append(1)
        timing(len(tries) > 1, "a period missed")
        return "passed"

    assert real_time(check) == "passed" and len(tries) == 2
    said = [v for k, v in request.node.user_properties if k == "real_time_retry"]
    assert len(said) == 1 and "a period missed" in said[0]


def test_a_stop_in_the_machines_stalls_twice_is_skipped_and_says_so():
    """Both tries stopped on missed periods that were mostly in the stall witness's
    stalls (tests/lockstepruns.timing_of_the_stop): skipped, shown, with both tries'
    figures; the same stops unwitnessed on a quiet machine fail (the test above)."""

    def check():
        raise TimingError("stopped on the machine's timing: 10 misses", witnessed=True)

    with pytest.warns(RealTimeRetry), pytest.raises(pytest.skip.Exception) as e:
        real_time(check)
    said = str(e.value)
    assert "the stops came in its stalls" in said and "stalled (the witness)" in said, said
