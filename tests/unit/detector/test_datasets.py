from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from services.detector.datasets import label_path, list_images, load_dataset, read_labels, write_training_yaml
from tests.unit.detector.synthetic import write_dataset


def test_label_path_replaces_the_last_images_folder() -> None:
    assert label_path(Path("/d/images/train/a.png")) == Path("/d/labels/train/a.txt")
    assert label_path(Path("/images/x/images/b.jpg")) == Path("/images/x/labels/b.txt")


def test_dataset_paths_resolve_against_its_folder_not_the_working_directory(tmp_path: Path) -> None:
    root = write_dataset(tmp_path / "ds", n_train=4, n_val=2)
    dataset = load_dataset(root)
    assert dataset.names == {0: "chair", 1: "sofa"}
    assert [p.name for p in list_images(dataset.train)] == ["000.png", "001.png", "002.png", "003.png"]
    assert len(list_images(dataset.val)) == 2
    written = yaml.safe_load(write_training_yaml(dataset, None, tmp_path / "t.yaml").read_text())
    assert all(Path(p).is_absolute() for p in written["train"] + written["val"])


def test_labels_come_back_as_pixel_boxes(tmp_path: Path) -> None:
    root = write_dataset(tmp_path / "ds", n_train=1, n_val=1)
    classes, got = read_labels(root / "images" / "train" / "000.png", 64, 64)
    assert classes.tolist() == [0]
    assert got.shape == (1, 4) and np.all(got >= 0) and np.all(got <= 64)


def test_a_folder_without_data_yaml_is_refused(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"data\.yaml"):
        load_dataset(tmp_path)


def test_gibson_split_holds_out_every_fifth_house_by_name() -> None:
    from services.detector.datasets import gibson_detector_split

    houses = [
        "Allensville",
        "Beechwood",
        "Benevolence",
        "Coffeen",
        "Cosmos",
        "Forkland",
        "Hanson",
        "Hiteman",
        "Klickitat",
        "Lakeville",
        "Leonardo",
        "Lindenwood",
        "Marstons",
        "Merom",
        "Mifflinburg",
        "Newfields",
        "Onaga",
        "Pinesdale",
        "Pomaria",
        "Ranchester",
        "Shelbyville",
        "Stockman",
        "Tolstoy",
        "Wainscott",
        "Woodbine",
    ]
    train, held = gibson_detector_split(list(reversed(houses)))  # order given does not matter
    assert held == ["Cosmos", "Lakeville", "Mifflinburg", "Ranchester", "Woodbine"]
    assert len(train) == 20 and not set(train) & set(held) and set(train) | set(held) == set(houses)
    assert gibson_detector_split(["B", "A"]) == (["A", "B"], [])


def test_segmentation_labels_come_back_as_the_boxes_of_their_outlines(tmp_path: Path) -> None:
    image = tmp_path / "images" / "train" / "a.jpg"
    image.parent.mkdir(parents=True)
    image.write_bytes(b"")
    label = label_path(image)
    label.parent.mkdir(parents=True)
    # an L-shaped chair outline (class 1) and a plain box (class 3) in one file
    label.write_text("1 0.1 0.2 0.5 0.2 0.5 0.4 0.3 0.4 0.3 0.8 0.1 0.8\n3 0.5 0.5 0.2 0.1\n")
    classes, boxes = read_labels(image, 100, 200)
    assert classes.tolist() == [1, 3]
    assert boxes[0] == pytest.approx([10, 40, 50, 160])
    assert boxes[1] == pytest.approx([40, 90, 60, 110])
    label.write_text("2 0.1 0.2 0.3\n")  # neither 4 box values nor x y pairs
    with pytest.raises(ValueError, match="neither a box"):
        read_labels(image, 100, 200)
