"""Language descriptions of frontiers: the objects their observations show, and the sentences to score.

Pure: takes detections (or plain object words) and returns small frozen
dataclasses. The thesis's template is "A room containing o1, o2, ..., and L."
where L is the candidate label; the *context prefix* is that sentence up to and
including "and", and the label's continuation is " L." (see :func:`sentence_parts`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

from objnav.contracts.common import Detection

ROOM_PREFIX = "A room containing"


class ObjectOrder(StrEnum):
    FREQUENCY = "frequency"
    """Objects seen in the most frames first; ties by highest confidence, then first seen."""
    CONFIDENCE = "confidence"
    """Highest single-detection confidence first; ties by frequency, then first seen."""


@dataclass(frozen=True)
class ObjectCount:
    name: str
    frames: int
    """Number of the frontier's frames in which the object was detected."""
    detections: int
    """Number of detections of the object over all frames."""
    max_confidence: float


@dataclass(frozen=True)
class Description:
    """What a frontier's observations show.

    ``per_frame``: the raw object words of each frame, in detection order.
    ``objects``: de-duplicated, ordered and capped; ``dropped``: the names cut by the cap.
    """

    per_frame: tuple[tuple[str, ...], ...]
    objects: tuple[ObjectCount, ...]
    dropped: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.objects)

    @property
    def empty(self) -> bool:
        return not self.objects

    @property
    def context(self) -> str:
        """The context prefix shared by every label's sentence (empty description: the bare prefix)."""
        return sentence_parts(self.names, "")[0]


def normalise_word(word: str) -> str:
    """Lower case, single spaces, underscores as spaces (``potted_plant`` -> ``potted plant``)."""
    return " ".join(word.replace("_", " ").split()).lower()


def describe(
    frames: Sequence[Sequence[Detection]],
    *,
    min_confidence: float = 0.0,
    order: ObjectOrder = ObjectOrder.FREQUENCY,
    max_objects: int = 12,
    exclude: Sequence[str] = (),
) -> Description:
    """Describe one frontier from its frames' detections.

    Parameters
    ----------
    frames : one sequence of detections per observation frame of the frontier.
    min_confidence : detections below it are ignored (the detector applies its own threshold too).
    order : which objects come first (and survive the cap).
    max_objects : cap on the number of objects in the sentence (>= 1).
    exclude : object words left out of the description (e.g. ``"wall"``).
    """
    if max_objects < 1:
        raise ValueError("max_objects must be >= 1")
    excluded = {normalise_word(w) for w in exclude}
    per_frame: list[tuple[str, ...]] = []
    frames_seen: dict[str, int] = {}
    detections: dict[str, int] = {}
    best: dict[str, float] = {}
    first_seen: dict[str, int] = {}
    for frame in frames:
        words: list[str] = []
        for det in frame:
            word = normalise_word(det.category)
            if det.confidence < min_confidence or not word or word in excluded:
                continue
            words.append(word)
            detections[word] = detections.get(word, 0) + 1
            best[word] = max(best.get(word, 0.0), det.confidence)
            first_seen.setdefault(word, len(first_seen))
        for word in set(words):
            frames_seen[word] = frames_seen.get(word, 0) + 1
        per_frame.append(tuple(words))
    counts = [
        ObjectCount(name=w, frames=frames_seen[w], detections=detections[w], max_confidence=best[w])
        for w in first_seen
    ]
    if order == ObjectOrder.FREQUENCY:
        counts.sort(key=lambda o: (-o.frames, -o.detections, -o.max_confidence, first_seen[o.name]))
    else:
        counts.sort(key=lambda o: (-o.max_confidence, -o.frames, first_seen[o.name]))
    return Description(
        per_frame=tuple(per_frame),
        objects=tuple(counts[:max_objects]),
        dropped=tuple(o.name for o in counts[max_objects:]),
    )


def describe_words(
    words: Sequence[str], *, max_objects: int = 12, exclude: Sequence[str] = ()
) -> Description:
    """Describe from a plain object list (one "frame"): repeated words count as more detections."""
    frame = [Detection(category=w, confidence=1.0, box_xyxy_px=(0, 0, 0, 0), source="words") for w in words]
    return describe([frame], max_objects=max_objects, exclude=exclude)


def sentence_parts(objects: Sequence[str], label: str) -> tuple[str, str]:
    """Split the thesis sentence for ``objects`` and ``label`` into (context prefix, label continuation).

    >>> sentence_parts(["bed", "lamp"], "chair")
    ('A room containing bed, lamp, and', ' chair.')
    >>> sentence_parts(["sink"], "toilet")
    ('A room containing sink and', ' toilet.')
    >>> sentence_parts([], "bed")
    ('A room containing', ' bed.')
    """
    items = list(objects)
    if not items:
        prefix = ROOM_PREFIX
    elif len(items) == 1:
        prefix = f"{ROOM_PREFIX} {items[0]} and"
    else:
        prefix = f"{ROOM_PREFIX} {', '.join(items)}, and"
    return prefix, f" {label}." if label else ""


def object_phrase(objects: Sequence[str]) -> str:
    """English list: "sink", "sink and towel", "sink, towel, and cup" (empty: "")."""
    items = list(objects)
    if len(items) <= 2:
        return " and ".join(items)
    return f"{', '.join(items[:-1])}, and {items[-1]}"


def room_sentence(objects: Sequence[str]) -> str:
    """The description alone (no label): "A room containing sink and towel." (empty: "A room.")."""
    return f"{ROOM_PREFIX} {object_phrase(objects)}." if objects else "A room."


def sentence(objects: Sequence[str], label: str) -> str:
    """The thesis's sentence: "A room containing o1, o2, ..., and L."."""
    prefix, continuation = sentence_parts(objects, label)
    return prefix + continuation
