"""Stereo pairing by stamp, and a pair that waits one pair's time for its camera_info."""

from __future__ import annotations

import pytest

from mario_vo.pairing import StereoPairer


def _pair(p: StereoPairer, stamp: int, first: str = "left") -> tuple[list, list]:
    """Both halves of one pair, ``first`` first; what the second half returned."""
    second = "right" if first == "left" else "left"
    assert p.add_image(first, stamp, f"{first}{stamp}") == ([], [])
    return p.add_image(second, stamp, f"{second}{stamp}")


def test_a_pair_is_ready_once_both_halves_and_both_infos_are_in() -> None:
    p: StereoPairer[str] = StereoPairer()
    assert p.add_info("left") == [] and p.add_info("right") == []
    ready, given_up = _pair(p, 10, first="right")
    assert given_up == [] and [(r.stamp_ns, r.left, r.right) for r in ready] == \
        [(10, "left10", "right10")]


def test_the_first_pair_waits_for_a_camera_info_lost_in_discovery() -> None:
    """The drive of 25 Dec (orchard-loop:20x3, field, seed 2): the first pair's right
    camera_info was lost, and VO started a frame late. Now the pair waits for the next
    info, and is processed before the pair that brought it."""
    p: StereoPairer[str] = StereoPairer()
    p.add_info("left")                      # the right one never arrives for pair 10
    assert _pair(p, 10) == ([], [])         # held, not failed
    assert p.missing_info == ["right"]
    p.add_info("left")                      # pair 20's infos, published before its images
    released = p.add_info("right")
    assert [r.stamp_ns for r in released] == [10]
    ready, given_up = _pair(p, 20)
    assert [r.stamp_ns for r in ready] == [20] and given_up == []


def test_a_camera_without_camera_info_is_reported_one_pair_late() -> None:
    p: StereoPairer[str] = StereoPairer()
    assert _pair(p, 10) == ([], [])
    ready, given_up = _pair(p, 20)
    assert ready == [] and [g.stamp_ns for g in given_up] == [10]
    ready, given_up = _pair(p, 30)
    assert ready == [] and [g.stamp_ns for g in given_up] == [20]
    assert p.missing_info == ["left", "right"]


def test_older_halves_are_dropped_once_a_newer_pair_completes_and_pending_is_bounded() -> None:
    p: StereoPairer[str] = StereoPairer(max_pending=2)
    p.add_info("left")
    p.add_info("right")
    p.add_image("left", 10, "l10")          # its right half never comes
    ready, _ = _pair(p, 20)
    assert [r.stamp_ns for r in ready] == [20]
    assert p.add_image("right", 10, "r10") == ([], [])  # too late: 10 is older than 20...
    for stamp in (30, 40, 50):                         # ...and lone halves stay bounded
        p.add_image("left", stamp, f"l{stamp}")
    ready, _ = p.add_image("right", 30, "r30")
    assert ready == []                      # 30's left half was dropped (max_pending 2)
    ready, _ = p.add_image("right", 50, "r50")
    assert [r.stamp_ns for r in ready] == [50]


def test_bad_sides_and_sizes_are_refused() -> None:
    with pytest.raises(ValueError, match="max_pending"):
        StereoPairer(max_pending=0)
    p: StereoPairer[str] = StereoPairer()
    with pytest.raises(ValueError, match="side"):
        p.add_image("centre", 1, "x")
    with pytest.raises(ValueError, match="side"):
        p.add_info("middle")


def test_a_pair_sent_again_is_not_processed_twice() -> None:
    """The twin sends a pair again when VO has not answered it in time. VO may have had it
    all along (only slow): the repeat is dropped, whichever half comes first, and so is a
    repeat of a pair still waiting for its camera_info."""
    p: StereoPairer[str] = StereoPairer()
    p.add_info("left")
    p.add_info("right")
    assert [r.stamp_ns for r in _pair(p, 10)[0]] == [10]
    assert _pair(p, 10, first="right") == ([], [])   # the repeat: nothing to process
    assert [r.stamp_ns for r in _pair(p, 20)[0]] == [20]   # the next pair as ever

    q: StereoPairer[str] = StereoPairer()
    assert _pair(q, 10) == ([], [])                 # held for its camera_info
    assert _pair(q, 10) == ([], [])                 # sent again: still one pair waiting
    q.add_info("left")
    assert [r.stamp_ns for r in q.add_info("right")] == [10]


def test_a_half_lost_on_the_way_is_completed_by_the_pair_sent_again() -> None:
    p: StereoPairer[str] = StereoPairer()
    p.add_info("left")
    p.add_info("right")
    assert p.add_image("right", 10, "r10") == ([], [])   # the left half was lost
    ready, given_up = p.add_image("left", 10, "l10")    # the twin sends both again...
    assert given_up == [] and [(r.stamp_ns, r.left, r.right) for r in ready] == \
        [(10, "l10", "r10")]
    assert p.add_image("right", 10, "r10") == ([], [])   # ...and its right half is a repeat
