"""Segmentation class table: one id per kind of scene object (labels, COCO categories and evaluation use it)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SegClass:
    """One segmentation class: integer id (the value in a class map), name and whether it is a distractor."""

    id: int
    name: str
    distractor: bool
    doc: str


SEG_CLASSES: tuple[SegClass, ...] = (
    SegClass(0, "seabed", False, "terrain sediment, and pixels where nothing was hit"),
    SegClass(1, "cable", False, "the target cable (exact: the cable geoms)"),
    SegClass(2, "rock", True, "rocks, boulders, carbonate rubble"),
    SegClass(3, "linear_debris", True, "rope, chain, disused cable, pipe: hard negatives for a cable detector"),
    SegClass(4, "trawl_scar", True, "trawl-door scars and anchor drag marks (groove and berms)"),
    SegClass(5, "gravel_shell", True, "gravel and shell-hash patches"),
    SegClass(6, "sediment_mound", False, "sediment mound, scour berms and scour pit at cable burial transitions"),
    SegClass(7, "biota", True, "bacterial mats and encrusting fauna patches on the seabed"),
    SegClass(8, "vehicle", False, "the vehicle's own geoms"),
)
CLASS_ID: dict[str, int] = {c.name: c.id for c in SEG_CLASSES}
CLASS_NAMES: tuple[str, ...] = tuple(c.name for c in SEG_CLASSES)
N_CLASSES = len(SEG_CLASSES)
