from __future__ import annotations

from services.detector.core.vocabulary import build_aliases, map_class_names, normalise, to_category


def test_coco_voc_and_snake_case_spellings_map_to_objnav_categories() -> None:
    aliases = build_aliases()
    assert to_category("sofa", aliases) == "couch"
    assert to_category("tvmonitor", aliases) == "tv"
    assert to_category("TV", aliases) == "tv"
    assert to_category("pottedplant", aliases) == "potted plant"
    assert to_category("Potted_Plant", aliases) == "potted plant"
    assert to_category("plant", aliases) == "potted plant"
    assert to_category("couch", aliases) == "couch"
    assert to_category("dining-table", aliases) == "dining table"


def test_unknown_names_pass_through_normalised() -> None:
    assert to_category("  Refrigerator ", build_aliases()) == "refrigerator"
    assert normalise("cell__phone") == "cell phone"


def test_overrides_replace_builtins_and_empty_string_drops_a_class() -> None:
    aliases = build_aliases({"Sofa": "bed", "person": ""})
    assert to_category("sofa", aliases) == "bed"
    assert to_category("person", aliases) is None
    names = {0: "person", 1: "chair", 2: "tvmonitor"}
    assert map_class_names(names, aliases) == {0: None, 1: "chair", 2: "tv"}
