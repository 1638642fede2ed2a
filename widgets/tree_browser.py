"""One channel's decision tree: the question at each split, counts, leaf-mean sparklines, provenance.

Selecting a leaf asks (sigLeafSelected) for its members, which the workspace hands back as rows
(utterance, phone, time); double-clicking a member asks to open that recording there. The
widget only displays what it is given (a `core.trees.Tree` and the model's questions).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from PySide6.QtCore import QModelIndex, QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QPainter, QPainterPath, QPen, QStandardItem, QStandardItemModel
from PySide6.QtWidgets import (QAbstractItemView, QHBoxLayout, QHeaderView, QLabel, QLineEdit,
                               QSplitter, QStyle, QStyledItemDelegate, QTableWidget,
                               QTableWidgetItem, QTreeView, QVBoxLayout, QWidget)
from widgets.palette import MUTED

NODE_ROLE = Qt.ItemDataRole.UserRole + 1     # node id (int) on column 0
MEAN_ROLE = Qt.ItemDataRole.UserRole + 2     # the node's mean trajectory (list of floats)
LEAF_ROLE = Qt.ItemDataRole.UserRole + 3     # True on column 0 of a leaf
LEAF_COLOUR = "#ff6b6b"
SPLIT_COLOUR = "#8ab4f8"


@dataclass
class MemberRow:
    """One training triviseme of a leaf: where it came from."""

    utterance: str
    index: int                                   # centre phone index in the utterance
    triphone: tuple[str, str, str] | None = None
    start: float | None = None                   # centre phone start (s)
    end: float | None = None


class SparklineDelegate(QStyledItemDelegate):
    """Paints a node's mean trajectory as a small line, on one scale for the whole tree."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.lo, self.hi = 0.0, 1.0

    def paint(self, painter: QPainter, option, index: QModelIndex) -> None:
        values = index.data(MEAN_ROLE)
        if option.state & QStyle.StateFlag.State_Selected:
            painter.fillRect(option.rect, option.palette.highlight())
        if not values:
            return
        v = np.asarray(values, dtype=float)
        r = QRectF(option.rect).adjusted(4, 3, -4, -3)
        span = self.hi - self.lo if self.hi > self.lo else 1.0
        xs = np.linspace(r.left(), r.right(), len(v))
        ys = r.bottom() - (v - self.lo) / span * r.height()
        path = QPainterPath(QPointF(xs[0], ys[0]))
        for x, y in zip(xs[1:], ys[1:]):
            path.lineTo(QPointF(x, y))
        painter.save()
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        leaf = index.siblingAtColumn(0).data(LEAF_ROLE)
        painter.setPen(QPen(QColor(LEAF_COLOUR if leaf else SPLIT_COLOUR), 1.4))
        painter.drawPath(path)
        painter.restore()


class TreeBrowser(QWidget):
    """A QTreeView of one tree and the member list of the selected leaf."""

    sigLeafSelected = Signal(int)            # node id of the selected leaf (-1: a split / none)
    sigMemberActivated = Signal(str, int)    # utterance id, centre phone index (double-click)
    sigFindRequested = Signal(str)           # text typed in the find box ("l-c+r")

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.title = QLabel("")
        self.title.setStyleSheet(f"color: {MUTED};")
        self.find = QLineEdit()
        self.find.setPlaceholderText("find leaf of triphone  l-c+r  ⏎")
        self.find.setClearButtonEnabled(True)
        self.find.setMaximumWidth(200)
        self.find.returnPressed.connect(lambda: self.sigFindRequested.emit(self.find.text()))
        self.model = QStandardItemModel(0, 3, self)
        # the tree is drawn in the last column, so the sparkline and count stay in view
        # however deep the node is (its text scrolls sideways instead)
        self.model.setHorizontalHeaderLabels(["mean", "n", "split question / leaf"])
        self.view = QTreeView()
        self.view.setModel(self.model)
        self.view.setUniformRowHeights(True)
        self.view.setIndentation(12)
        self.view.setAlternatingRowColors(True)
        self.view.setEditTriggers(QAbstractItemView.EditTrigger.NoEditTriggers)
        self.view.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.view.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.sparkline = SparklineDelegate(self.view)
        self.view.setItemDelegateForColumn(0, self.sparkline)
        self.view.setTreePosition(2)
        hdr = self.view.header()
        hdr.setStretchLastSection(True)
        hdr.setSectionResizeMode(0, QHeaderView.ResizeMode.Fixed)
        hdr.setSectionResizeMode(1, QHeaderView.ResizeMode.Fixed)
        hdr.setSectionResizeMode(2, QHeaderView.ResizeMode.ResizeToContents)
        hdr.resizeSection(0, 70)
        hdr.resizeSection(1, 42)
        self.view.selectionModel().currentRowChanged.connect(self._current_changed)
        self.members = QTableWidget(0, 4)
        self.members.setHorizontalHeaderLabels(["utterance", "phone", "triphone", "time (s)"])
        self.members.verticalHeader().hide()
        self.members.setEditTriggers(QAbstractItemView.EditTrigger.NoEditTriggers)
        self.members.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.members.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.members.setAlternatingRowColors(True)
        self.members.verticalHeader().setDefaultSectionSize(20)
        self.members.horizontalHeader().setStretchLastSection(True)
        self.members.setToolTip("The training trivisemes pooled in this leaf; double-click or "
                                "Enter opens the recording there")
        self.members.cellActivated.connect(self._member_activated)
        self.members.cellDoubleClicked.connect(self._member_activated)
        self.members_title = QLabel("<b>Leaf members</b>")
        top = QHBoxLayout()
        top.setContentsMargins(0, 0, 0, 0)
        top.addWidget(self.title, 1)
        top.addWidget(self.find)
        right = QWidget()
        rl = QVBoxLayout(right)
        rl.setContentsMargins(0, 0, 0, 0)
        rl.setSpacing(2)
        rl.addWidget(self.members_title)
        rl.addWidget(self.members, 1)
        split = QSplitter(Qt.Orientation.Vertical)
        split.addWidget(self.view)
        split.addWidget(right)
        split.setStretchFactor(0, 3)
        split.setStretchFactor(1, 2)
        split.setSizes([300, 160])
        self.splitter = split
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(3)
        lay.addLayout(top)
        lay.addWidget(split, 1)
        self._items: dict[int, QStandardItem] = {}
        self._rows: list[MemberRow] = []
        self._tree = None

    # ---- the tree -----------------------------------------------------------------------------
    def set_tree(self, tree, questions: Sequence, units: str = "", message: str = "") -> None:
        """Show `tree` (a core.trees.Tree; None clears, showing `message`) whose split nodes
        index `questions`."""
        self._tree = tree
        self.model.removeRows(0, self.model.rowCount())
        self._items = {}
        self.set_members([])
        if tree is None:
            self.title.setText(message or "no model selected")
            return
        means = np.stack([np.asarray(n.mean, float) for n in tree.nodes])
        self.sparkline.lo, self.sparkline.hi = float(means.min()), float(means.max())
        n_leaves = sum(1 for n in tree.nodes if n.is_leaf)
        self.title.setText(f"<b>{tree.channel}</b>: {n_leaves} leaves, {len(tree.nodes)} nodes, "
                           f"depth {tree.depth}")
        stack = [(0, self.model.invisibleRootItem(), "")]
        while stack:                              # iterative: trees can be deep
            nid, parent, branch = stack.pop()
            node = tree.nodes[nid]
            if node.is_leaf:
                text = f"{branch}leaf {nid}"
            else:
                q = questions[node.question]
                text = f"{branch}{q.text}?" + ("  (forced)" if node.forced else "")
            name = QStandardItem(text)
            name.setForeground(QColor(LEAF_COLOUR if node.is_leaf else "#e8eaed"))
            tip = [f"node {nid}: {node.count} trivisemes"]
            if node.is_leaf and node.std is not None:
                tip.append("mean " + ", ".join(f"{v:.3g}" for v in node.mean))
                tip.append("std  " + ", ".join(f"{v:.3g}" for v in node.std))
            elif not node.is_leaf:
                q = questions[node.question]
                tip.append(getattr(q, "description", q.text))
                if node.delta_d is not None:
                    tip.append(f"improvement ΔD = {node.delta_d:.4g}")
            name.setToolTip("\n".join(tip))
            count = QStandardItem(str(node.count))
            count.setTextAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
            spark = QStandardItem("")
            spark.setData([float(v) for v in node.mean], MEAN_ROLE)
            spark.setToolTip("mean trajectory (10 points" + (f", {units}" if units else "") + ")")
            for it in (spark, count, name):
                it.setEditable(False)
                it.setData(int(nid), NODE_ROLE)
                it.setData(bool(node.is_leaf), LEAF_ROLE)
            parent.appendRow([spark, count, name])
            self._items[nid] = spark             # column 0 holds the children
            if not node.is_leaf:
                # pushed no first so that yes is popped (and shown) first
                stack.append((node.no, spark, "no · "))
                stack.append((node.yes, spark, "yes · "))
        self.view.expandToDepth(2)

    @property
    def tree(self):
        return self._tree

    def leaf_nodes(self) -> list[int]:
        """Node ids of the leaves shown, in display order."""
        out = []

        def walk(item: QStandardItem) -> None:
            for r in range(item.rowCount()):
                child = item.child(r, 0)
                if child.data(LEAF_ROLE):
                    out.append(int(child.data(NODE_ROLE)))
                walk(child)
        walk(self.model.invisibleRootItem())
        return out

    def n_leaves(self) -> int:
        return len(self.leaf_nodes())

    def select_node(self, node: int) -> None:
        """Select and reveal node `node` (emits sigLeafSelected if it is a leaf)."""
        item = self._items.get(int(node))
        if item is None:
            return
        idx = item.index()
        self.view.scrollTo(idx)
        self.view.setCurrentIndex(idx)

    def current_node(self) -> int:
        idx = self.view.currentIndex()
        return int(idx.siblingAtColumn(0).data(NODE_ROLE)) if idx.isValid() else -1

    def _current_changed(self, current: QModelIndex, _previous=None) -> None:
        if not current.isValid():
            self.sigLeafSelected.emit(-1)
            return
        first = current.siblingAtColumn(0)
        self.sigLeafSelected.emit(int(first.data(NODE_ROLE)) if first.data(LEAF_ROLE)
                                  else -1)

    # ---- members ------------------------------------------------------------------------------
    def set_members(self, rows: Sequence[MemberRow]) -> None:
        """List a leaf's members (empty: none selected)."""
        self._rows = list(rows)
        self.members.setRowCount(len(self._rows))
        for r, m in enumerate(self._rows):
            tri = f"{m.triphone[0]}-{m.triphone[1]}+{m.triphone[2]}" if m.triphone else "?"
            phone = m.triphone[1] if m.triphone else f"#{m.index}"
            when = f"{m.start:.3f}–{m.end:.3f}" if m.start is not None else "?"
            for c, text in enumerate((m.utterance, phone, tri, when)):
                it = QTableWidgetItem(text)
                if c == 3:
                    it.setTextAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
                self.members.setItem(r, c, it)
        self.members.resizeColumnsToContents()
        self.members_title.setText(f"<b>Leaf members</b>  ({len(self._rows)})" if self._rows
                                   else "<b>Leaf members</b>  <span style='color:#8a8f98'>"
                                        "select a leaf</span>")

    def member_ids(self) -> list[tuple[str, int]]:
        """(utterance, centre index) of the members listed, in order."""
        return [(m.utterance, m.index) for m in self._rows]

    def _member_activated(self, row: int, _col: int = 0) -> None:
        if 0 <= row < len(self._rows):
            m = self._rows[row]
            self.sigMemberActivated.emit(m.utterance, int(m.index))
