"""The one numpy-to-JSON conversion, used by the store, models, evaluation, experiments, export."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from core.jsonvalues import json_default, plain, plain_finite


def test_plain_turns_numpy_into_python_and_keeps_nan_unless_finite():
    obj = {1: np.float32(0.5), "a": np.arange(3), "t": (np.int64(2), np.bool_(True)),
           "p": Path("x/y.wav"), "n": [np.nan, float("inf")]}
    out = plain(obj)
    assert out["1"] == 0.5 and type(out["1"]) is float
    assert out["a"] == [0, 1, 2] and all(type(v) is int for v in out["a"])
    assert out["t"] == [2, True] and type(out["t"][1]) is bool
    assert out["p"] == "x/y.wav" and math.isnan(out["n"][0])
    assert plain_finite(obj)["n"] == [None, None]
    assert json.loads(json.dumps(plain_finite(obj)))["a"] == [0, 1, 2]


def test_json_default_is_the_same_rule_for_dumps():
    text = json.dumps({"x": np.float64(1.5), "v": np.zeros(2), "s": {3}}, default=json_default)
    assert json.loads(text) == {"x": 1.5, "v": [0.0, 0.0], "s": [3]}
    with pytest.raises(TypeError, match="cannot store a object as JSON"):
        json.dumps(object(), default=json_default)


def test_every_writer_uses_it():
    import core.evaluation as ev
    import core.experiments.output as out
    import core.export.shapekeys as sk
    import core.store.codec as codec
    import core.trees.model_io as mio
    assert ev._clean is plain_finite and out._clean is plain_finite
    assert mio._plain is plain and sk._plain is plain and codec._jsonable is json_default


def test_models_and_shape_key_maps_report_bad_numbers_alike():
    from core.errors import BadInput, ModelError
    from core.export.shapekeys import ShapeKeyMap
    from core.jsoncheck import JsonCheck
    from core.trees.model_io import _Check
    d = json.loads(ShapeKeyMap.default().to_json())
    d["keys"][0]["scale"] = "big"
    with pytest.raises(BadInput) as e:
        ShapeKeyMap.from_dict(d, file="m.json")
    assert 'expected a finite number, got "big"' in str(e.value) and "m.json" in str(e.value)
    with pytest.raises(ModelError) as e2:
        _Check("model.json").get({"scale": "big"}, "scale", "params", "num")
    assert 'params.scale: expected a finite number, got "big"' in str(e2.value)
    assert issubclass(_Check, JsonCheck)
