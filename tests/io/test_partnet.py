"""PartNet reader on a hand-written minimal tree (nested children, multi-obj leaves;
the `write_minimal_partnet` fixture of tests/conftest.py)."""

from __future__ import annotations

import numpy as np
import pytest

from partsym.datasets.index import build_index, category_slug, plan_dataset
from partsym.errors import InputError
from partsym.io.partnet import index_partnet, leaf_parts, load_partnet_shape, read_hierarchy


def test_leaves_depth_first_with_paths(tmp_path, write_minimal_partnet):
    shape = write_minimal_partnet(tmp_path)
    leaves = leaf_parts(read_hierarchy(shape / "result_after_merging.json"))
    assert [leaf.id for leaf in leaves] == [4, 5, 6]
    assert leaves[0].objs == ("new-0", "new-1")
    assert leaves[1].path == ("chair", "chair_base", "regular_leg_base", "leg")


def test_load_shape_unions_objs_per_leaf(tmp_path, write_minimal_partnet):
    shape = load_partnet_shape(write_minimal_partnet(tmp_path))
    assert shape.part_names == ["seat_surface", "leg", "leg"] and shape.part_ids == [4, 5, 6]
    assert shape.face_part.shape == (len(shape.faces),)
    # Two 12-triangle boxes for the seat, one per leg.
    assert np.bincount(shape.face_part).tolist() == [24, 12, 12]
    seat = shape.vertices[np.unique(shape.faces[shape.face_part == 0])]
    assert np.isclose(seat[:, 2].min(), -0.25) and np.isclose(seat[:, 2].max(), 0.25)


def test_index_and_plan(tmp_path, write_minimal_partnet):
    write_minimal_partnet(tmp_path)
    entries = index_partnet(tmp_path)
    assert [(e.sid, e.category, e.split) for e in entries] == [("1234", "Chair", "test")]
    table = build_index(tmp_path)
    assert table.loc[0, "n_parts"] == 3 and table.loc[0, "error"] == ""
    planned = plan_dataset({"kind": "partnet", "root": str(tmp_path), "categories": ["Chair"]})
    assert [p.sid for p in planned] == ["1234"]
    assert category_slug("StorageFurniture") == "storage_furniture"


def test_broken_shapes_reported(tmp_path, write_minimal_partnet):
    shape = write_minimal_partnet(tmp_path)
    (shape / "objs" / "new-2.obj").unlink()
    with pytest.raises(InputError, match="new-2.obj: obj file named in the hierarchy is missing"):
        load_partnet_shape(shape)
    (shape / "result_after_merging.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_partnet_shape(shape)
    table = build_index(tmp_path)
    assert table.loc[0, "n_parts"] == -1 and "not valid JSON" in table.loc[0, "error"]
    with pytest.raises(InputError, match="not a PartNet root"):
        index_partnet(tmp_path / "nowhere")
