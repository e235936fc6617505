"""The progress of a batch, as both the terminal bar and the dialog show it.

:class:`BatchProgress` counts the pairs done, skipped (already done by an earlier run), failed and remaining, and
the rate in pairs per minute over the pairs computed in this run; :func:`progress_bar_text` is the terminal's line.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BatchProgress:
    """A snapshot of a batch.

    Attributes
    ----------
    total : int
        Pairs in the batch.
    done, skipped, failed : int
        Pairs finished in this run, skipped (their products already in the folder), failed.
    elapsed_s : float
        Seconds since the first task was submitted.
    last : str
        One line on the last pair finished (``"s1_p01__s1_p02 done"``), or a stage of the batch.
    """

    total: int
    done: int = 0
    skipped: int = 0
    failed: int = 0
    elapsed_s: float = 0.0
    last: str = ""

    @property
    def finished(self) -> int:
        return self.done + self.skipped + self.failed

    @property
    def remaining(self) -> int:
        return self.total - self.finished

    @property
    def pairs_per_minute(self) -> float:
        """Pairs computed (done or failed) per minute of this run; 0 before the first."""
        computed = self.done + self.failed
        return 60.0 * computed / self.elapsed_s if computed and self.elapsed_s > 0 else 0.0

    @property
    def fraction(self) -> float:
        return self.finished / self.total if self.total else 1.0


def progress_counts_text(progress: BatchProgress) -> str:
    """``"4/6 done, 1 skipped, 0 failed, 1 remaining, 12.5 pairs/min"`` (skipped only when there are any)."""
    parts = [f"{progress.done + progress.skipped}/{progress.total} done"]
    if progress.skipped:
        parts.append(f"{progress.skipped} skipped")
    parts += [f"{progress.failed} failed", f"{progress.remaining} remaining",
              f"{progress.pairs_per_minute:.1f} pairs/min"]
    return ", ".join(parts)


def progress_bar_text(progress: BatchProgress, width: int = 30) -> str:
    """``"[##########----------]  4/6 done, 0 failed, 2 remaining, 12.5 pairs/min"`` (failed pairs as ``x``)."""
    if not progress.total:
        return f"[{'-' * width}] " + progress_counts_text(progress)
    ok = int(round(width * (progress.done + progress.skipped) / progress.total))
    bad = int(round(width * progress.finished / progress.total)) - ok
    bar = "#" * ok + "x" * max(bad, 0)
    return f"[{bar.ljust(width, '-')}] " + progress_counts_text(progress)


__all__ = ["BatchProgress", "progress_bar_text", "progress_counts_text"]
