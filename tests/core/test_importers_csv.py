"""The corpus CSV readers: exact values, NaN for empty cells, and precise errors."""
from __future__ import annotations

import numpy as np
import pytest

from core.errors import BadInput
from core.features import features_from_markers
from core.importers.csvio import frame_rate, read_features_csv, read_markers_csv
from core.model import CHANNELS, MARKERS, PointStatus

FEAT = "time,top_y,bottom_y,chin_y,left_x,right_x,width,roll\n"


def test_vtl_features_and_markers_values(vtl_dir):
    f = read_features_csv(vtl_dir / "A_s1_0000.features.csv")
    assert f.channels == CHANNELS
    assert f.values.shape == (49, 7)
    assert f.times[1] == pytest.approx(0.04)
    assert f.values[0].tolist() == [30.411, 42.228, 82.246, -38.659, 36.679, 75.347, 40.017]
    assert f.values[-1, 0] == pytest.approx(30.292)
    assert frame_rate(f.times) == 25.0
    m = read_markers_csv(vtl_dir / "A_s1_0000.markers.csv")
    assert m.markers == MARKERS
    assert m.xy.shape == (49, 6, 2)
    assert m.xy[0, 0].tolist() == [318.874, 225.368]        # nose of frame 0
    assert m.xy[1, 5].tolist() == [355.692, 260.745]        # right corner of frame 1
    assert (m.status == PointStatus.AUTO).all()
    # the features in the CSV are those of METHOD §1 computed from the markers (3-decimal rounding)
    np.testing.assert_allclose(features_from_markers(m).values, f.values, atol=2e-3)


def test_grid_empty_cells_become_nan(grid_dir):
    f = read_features_csv(grid_dir / "bbizzn.features.csv")
    assert f.values.shape == (75, 7)
    raw = (grid_dir / "bbizzn.features.csv").read_text().splitlines()[1:]
    empty = sum(c == "" for line in raw for c in line.split(","))
    assert empty == 84 and np.isnan(f.values).sum() == empty
    assert np.isnan(f.values[:12]).all() and np.isfinite(f.values[12:]).all()
    m = read_markers_csv(grid_dir / "bbizzn.markers.csv")
    assert (m.status[:12] == PointStatus.MISSING).all() and np.isnan(m.xy[:12]).all()
    assert (m.conf[:12] == 0).all() and (m.status[12:] == PointStatus.AUTO).all()


def test_missing_columns_are_named(tmp_path):
    p = tmp_path / "u.features.csv"
    p.write_text("time,top_y,bottom_y,chin_y,left_x,right_x\n0,1,2,3,4,5\n")
    with pytest.raises(BadInput) as e:
        read_features_csv(p)
    assert "missing column(s) width, roll" in str(e.value)
    assert str(p) in str(e.value)


def test_non_numeric_cell_names_file_row_and_column(tmp_path):
    p = tmp_path / "u.features.csv"
    p.write_text(FEAT + "0.00,1,2,3,4,5,6,7\n0.04,1,2,abc,4,5,6,7\n")
    with pytest.raises(BadInput) as e:
        read_features_csv(p)
    assert str(e.value) == f"{p}: row 3, column chin_y: non-numeric cell 'abc'"


def test_empty_binary_truncated_and_disordered(tmp_path):
    p = tmp_path / "u.features.csv"
    p.write_text("")
    with pytest.raises(BadInput, match="feature CSV is empty"):
        read_features_csv(p)
    p.write_bytes(b"\x00\x01\x02binary\xff\xfe" * 10)
    with pytest.raises(BadInput, match="binary file"):
        read_features_csv(p)
    p.write_text(FEAT + "0.00,1,2,3,4,5,6,7\n0.04,1,2\n")
    with pytest.raises(BadInput, match=r"row 3: 3 cells where the header has 8"):
        read_features_csv(p)
    p.write_text(FEAT + "0.04,1,2,3,4,5,6,7\n0.00,1,2,3,4,5,6,7\n")
    with pytest.raises(BadInput, match=r"row 3, column time: times do not increase"):
        read_features_csv(p)
    p.write_text(FEAT)
    with pytest.raises(BadInput, match="no data rows"):
        read_features_csv(p)


def test_marker_csv_missing_marker_columns(tmp_path):
    p = tmp_path / "u.markers.csv"
    p.write_text("frame,time,nose_x,nose_y,chin_x,chin_y\n0,0,1,2,3,4\n")
    with pytest.raises(BadInput) as e:
        read_markers_csv(p)
    assert "missing column(s) top_x, top_y, bottom_x, bottom_y, left_x, left_y, right_x, right_y" \
        in str(e.value)


def test_extra_feature_channels_are_kept(tmp_path):
    p = tmp_path / "u.features.csv"
    p.write_text(FEAT.strip() + ",LA\n0,1,2,3,4,5,6,7,8\n0.04,1,2,3,4,5,6,7,\n")
    f = read_features_csv(p)
    assert f.channels == CHANNELS + ("LA",)
    assert f.values[0, 7] == 8 and np.isnan(f.values[1, 7])
