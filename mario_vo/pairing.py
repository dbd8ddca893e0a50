"""Stereo pairing: left and right images matched by stamp, and held for their camera_info (pure).

A stereo pair is processed once both halves are in and both cameras' camera_info are known.
The intrinsics are static, so a pair that completes before the first camera_info does (the
info is best effort, like the images, and the first one is lost when the camera_info
subscription matches a moment after the image's: docs/vo.md, *The first pair's
camera_info*) waits for it, for one pair's time. It is processed as soon as an info comes,
before the pair after it; only when the next pair is complete and there is still no
camera_info is it given up, and reported as failed. So VO starts on the same frame however
discovery went, and a camera that never sends its camera_info is still reported frame by
frame, one frame late.

Generic over the image type (the node passes sensor_msgs/Image, the tests plain objects).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar("T")

SIDES = ("left", "right")


@dataclass(frozen=True)
class Pair(Generic[T]):
    """One stereo pair: its stamp (ns) and the two images."""

    stamp_ns: int
    left: T
    right: T


class StereoPairer(Generic[T]):
    """Matches halves by stamp and holds complete pairs until both camera_infos are known.

    ``max_pending``: unmatched halves kept (the oldest is dropped beyond it).
    """

    def __init__(self, max_pending: int = 8) -> None:
        if max_pending < 1:
            msg = f"max_pending must be >= 1, got {max_pending}"
            raise ValueError(msg)
        self.max_pending = max_pending
        self._halves: dict[int, dict[str, T]] = {}
        self._info: set[str] = set()
        self._waiting: Pair[T] | None = None
        self._completed_ns: int | None = None  # the stamp of the pair completed last

    @property
    def missing_info(self) -> list[str]:
        """The sides whose camera_info has not come yet."""
        return [s for s in SIDES if s not in self._info]

    def add_info(self, side: str) -> list[Pair[T]]:
        """A camera_info of ``side`` came; the pair that waited for it, if it is now ready."""
        self._check(side)
        self._info.add(side)
        if self._waiting is not None and not self.missing_info:
            pair, self._waiting = self._waiting, None
            return [pair]
        return []

    def add_image(self, side: str, stamp_ns: int, image: T
                  ) -> tuple[list[Pair[T]], list[Pair[T]]]:
        """One half. Returns (pairs to process now, oldest first; pairs given up for want of
        camera_info, to report as failed)."""
        self._check(side)
        if stamp_ns == self._completed_ns:  # a repeat of the pair already taken
            return [], []
        slot = self._halves.setdefault(stamp_ns, {})
        slot[side] = image
        ready: list[Pair[T]] = []
        given_up: list[Pair[T]] = []
        if len(slot) == len(SIDES):
            del self._halves[stamp_ns]
            self._completed_ns = stamp_ns
            for old in [s for s in self._halves if s < stamp_ns]:  # older halves never pair now
                del self._halves[old]
            pair = Pair(stamp_ns, slot["left"], slot["right"])
            if self._waiting is not None:  # a pair's time has gone by without camera_info
                given_up.append(self._waiting)
                self._waiting = None
            if self.missing_info:
                self._waiting = pair
            else:
                ready.append(pair)
        while len(self._halves) > self.max_pending:
            del self._halves[min(self._halves)]
        return ready, given_up

    @staticmethod
    def _check(side: str) -> None:
        if side not in SIDES:
            msg = f"side must be one of {SIDES}, got {side!r}"
            raise ValueError(msg)


__all__ = ["SIDES", "Pair", "StereoPairer"]
