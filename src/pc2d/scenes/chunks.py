"""How a sequence of scans is cut into scenes (SemanticKITTI / SynLiDAR)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SceneSpan:
    """One scene of a sequence: core frames start..end (inclusive) plus optional extension frames."""

    sequence: str
    start: int
    end: int
    frames: tuple[int, ...]  # every frame of the scene, in order; frames[0] is the reference (scene frame)

    @property
    def name(self) -> str:
        return f"{self.sequence}_{self.start:06d}_{self.end:06d}"

    @property
    def extension(self) -> tuple[bool, ...]:
        """Per frame: True for an extension scan (outside start..end)."""
        return tuple(not (self.start <= f <= self.end) for f in self.frames)


def scene_ranges(num_scans: int, per_scene: int) -> list[tuple[int, int]]:
    """Consecutive (start, end) ranges of ``per_scene`` scans covering 0..num_scans-1.

    The last partial range is kept as its own scene if it has at least per_scene/2 scans, otherwise it is
    merged into the previous scene (so no scan is dropped and no scene is tiny).
    """
    if num_scans <= 0:
        return []
    starts = list(range(0, num_scans, per_scene))
    if len(starts) > 1 and num_scans - starts[-1] < per_scene / 2:
        starts.pop()
    ends = [s - 1 for s in starts[1:]] + [num_scans - 1]
    return list(zip(starts, ends))


def extended_frames(start: int, end: int, num_scans: int, extension: int, step: int) -> tuple[int, ...]:
    """Frame list of a scene with extension (docs/paper-fidelity.md, "Data and scenes").

    Every ``step``-th frame from max(start-E, 0) up to start (exclusive), then start..end, then every
    ``step``-th frame from end+step up to min(end+E, last) (inclusive). E = 0 gives start..end.
    """
    before = range(max(start - extension, 0), start, step) if extension > 0 else range(0)
    after = range(end + step, min(end + extension, num_scans - 1) + 1, step) if extension > 0 else range(0)
    return tuple(before) + tuple(range(start, end + 1)) + tuple(after)


def sequence_scenes(sequence: str, num_scans: int, per_scene: int, extension: int = 0,
                    step: int = 2) -> list[SceneSpan]:
    """All scenes of one sequence."""
    return [SceneSpan(sequence, s, e, extended_frames(s, e, num_scans, extension, step))
            for s, e in scene_ranges(num_scans, per_scene)]
