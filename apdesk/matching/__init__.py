"""Image matching helpers (pure numpy + OpenCV, no Qt).

- :mod:`apdesk.matching.ncc` — sub-pixel refinement of a homologous point by
  normalised cross-correlation (the fine-tune after a click in the second image).
- :mod:`apdesk.matching.outliers` — the robust rule that flags large residuals.
"""

from apdesk.matching.ncc import RefineResult, refine_by_correlation
from apdesk.matching.outliers import ResidualFlags, flag_large_residuals, large_residual_mask, robust_sigma

__all__ = ["RefineResult", "refine_by_correlation", "ResidualFlags", "flag_large_residuals",
           "large_residual_mask", "robust_sigma"]
