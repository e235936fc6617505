"""Edits of a block's pair list as undo steps: Add pair, Remove pair, Propose pairs of the block overview.

One :class:`PairListCommand` is one step: the pairs it adds (at the end, in order) and the pair it removes (back in
its place, with its own basic points and settings, on undo). The block's ``pairs_changed`` event tells the views.
"""

from __future__ import annotations

from typing import Sequence

from PySide6.QtGui import QUndoCommand

from apdesk.project.block import Block, BlockPair, PairKey, propose_pairs
from apdesk.project.model import ProjectError


class PairListCommand(QUndoCommand):
    """Add ``added`` (keys, in order, at the end of the list) and remove ``removed`` (a key) — one undo step.

    Raises :class:`~apdesk.project.model.ProjectError` at construction when there is nothing to do or a key cannot be
    added or removed (an unknown image, a pair the block orients already either way round, a pair it does not
    hold), so that a refused edit never reaches the undo stack.
    """

    def __init__(self, block: Block, text: str, added: Sequence[PairKey] = (), removed: PairKey | None = None):
        super().__init__(text)
        self.block = block
        self.added = [BlockPair(str(left), str(right)) for left, right in added]
        self.removed = tuple(removed) if removed is not None else None
        self._removed: tuple[BlockPair, int] | None = None
        self._done_already = False
        if not self.added and self.removed is None:
            raise ProjectError("no_change", "no pair to add or remove")
        if self.removed is not None and not block.has_pair(self.removed):
            raise ProjectError("unknown_pair", f"the block does not orient {self.removed[0]} – {self.removed[1]}")
        seen = set()
        for pair in self.added:
            for image_id in pair.key:
                block.image(image_id)  # an unknown image raises here
            if pair.left == pair.right:
                raise ProjectError("bad_pair", f"a pair needs two different images, got {pair.left!r} twice")
            flipped = (pair.right, pair.left)
            taken = {self.removed} if self.removed is not None else set()
            if ((block.has_pair(pair.key) or block.has_pair(flipped)) and not ({pair.key, flipped} & taken)) \
                    or {pair.key, flipped} & seen:
                raise ProjectError("duplicate_pair", f"the block orients {pair.left} – {pair.right} already")
            seen.add(pair.key)

    @classmethod
    def done_already(cls, command: "PairListCommand") -> "PairListCommand":
        """The same step, done, for a new undo history: pushing it does not do it again; undo undoes it.

        The window's history starts anew with every pair shown (its point edits are that pair's); a pair-list edit
        is the block's, and is carried over this way (:meth:`apdesk.qt.block_view.BlockMode.show_pair`)."""
        step = cls.__new__(cls)
        QUndoCommand.__init__(step, command.text())
        step.block, step.added, step.removed = command.block, list(command.added), command.removed
        step._removed = command._removed
        step._done_already = True
        return step

    def redo(self) -> None:  # Qt override
        if self._done_already:  # pushed onto a new history: done before
            self._done_already = False
            return
        if self.removed is not None:
            self._removed = self.block.remove_pair(self.removed)
        for pair in self.added:
            self.block.add_pair(pair)

    def undo(self) -> None:  # Qt override
        for pair in reversed(self.added):
            self.block.remove_pair(pair.key)
        if self._removed is not None:
            pair, index = self._removed
            self.block.add_pair(pair, index)


def add_pair_command(block: Block, key: PairKey) -> PairListCommand:
    """Add pair ``key`` (the two photographs shown)."""
    return PairListCommand(block, f"Add pair {key[0]} – {key[1]}", added=[key])


def remove_pair_command(block: Block, key: PairKey) -> PairListCommand:
    """Remove pair ``key`` (undo puts it back in its place, with its basic points and settings)."""
    return PairListCommand(block, f"Remove pair {key[0]} – {key[1]}", removed=key)


def propose_pairs_command(block: Block) -> PairListCommand:
    """Add every proposed pair the block does not orient yet either way round
    (:func:`apdesk.project.block.propose_pairs`); ``no_change`` when there is none."""
    new = [key for key in propose_pairs(block)
           if not block.has_pair(key) and not block.has_pair((key[1], key[0]))]
    return PairListCommand(block, f"Propose pairs ({len(new)} added)", added=new)


__all__ = ["PairListCommand", "add_pair_command", "remove_pair_command", "propose_pairs_command"]
