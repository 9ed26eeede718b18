"""composer.time_limit: a sitting stops before a piece of work that would end past its limit."""

from composer.time_limit import next_fits


def test_no_limit_always_fits():
    assert next_fits(None, 1e9, [1e9])


def test_nothing_seen_yet_always_fits_so_a_sitting_does_one_piece():
    assert next_fits(0.0, 50.0, [])


def test_the_next_piece_is_taken_to_last_as_long_as_the_quickest_seen():
    # a compile epoch of 59 s, then steady 12 s ones: at 500 s of a 515 s limit one more fits
    # (512 s), at 504 s it does not (516 s)
    assert next_fits(515.0, 500.0, [59.0, 12.0, 13.0])
    assert not next_fits(515.0, 504.0, [59.0, 12.0, 13.0])


def test_only_the_compile_epoch_seen_is_taken_as_it_is():
    assert not next_fits(100.0, 59.0, [59.0])  # 118 s would overrun
    assert next_fits(120.0, 59.0, [59.0])


def test_the_end_exactly_at_the_limit_fits():
    assert next_fits(30.0, 20.0, [10.0])


def test_unknown_or_negative_seconds_are_not_taken_for_quick_ones():
    assert not next_fits(30.0, 25.0, [None, -1.0, 10.0])


def test_a_logs_seconds_are_its_records_that_have_a_number():
    from composer.time_limit import logged_seconds

    assert logged_seconds([{"seconds": 12.5}, {"epoch": 2}, {"seconds": None}, {"seconds": 3}]) == [12.5, 3]
