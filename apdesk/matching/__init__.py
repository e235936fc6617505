"""Image matching helpers (pure numpy + OpenCV, no Qt).

- :mod:`apdesk.matching.ncc` — sub-pixel refinement of a homologous point by
  normalised cross-correlation (the fine-tune after a click in the second image).

The mis-click check on the residuals lives in :mod:`apdesk.core.misclick`.
"""

from apdesk.matching.ncc import RefineResult, refine_by_correlation

__all__ = ["RefineResult", "refine_by_correlation"]
