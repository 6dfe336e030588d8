"""The reproduction report: the paper's 39 claims (and the 3D study's 9), each beside our
measurement and a verdict computed from the runs, and the writer of report.md / report.html /
claims.json (report3d.* for the 3D part).

Every verdict is a pure function of numbers (``verdict_01`` ... ``verdict_39``,
``verdict_3d_01`` ... ``verdict_3d_09``), with its criterion stated in the function and printed
in the report, so it can be tested on made-up data and nobody types a verdict in.
`evaluate(datas)` takes the figures' data (as returned by
``bumpyline.figures.get(key).data()``) and returns one `Verdict` per claim ("not measured" when
the figure it needs was not built); `evaluate_3d` does the same for the 3D figures.
`write_report(outdir, ...)` writes the report; report.html is self-contained (figures embedded
as base64 PNG) and readable offline.

The package's private modules: ``_verdict`` (`Verdict` and the four outcomes), ``_claims`` (the
2D claims 1-26, `evaluate`, `figure_checks`), ``_claims_added`` (the 2D claims 27-39),
``_claims_3d`` (the 3D claims, `evaluate_3d`) and
``_document`` (the Markdown/HTML writer: `write_report`, `write_report_3d`, `now_iso`).  A new
claim is one ``verdict_NN`` function, its entry in `CLAIMS` (or `CLAIMS_3D`) and its line in
`evaluate` (or `evaluate_3d`).
"""

from __future__ import annotations

from ._claims import (
                      CLAIMS,
                      CONDITION_LIMIT,
                      conditioned_excess,
                      evaluate,
                      figure_checks,
                      verdict_01,
                      verdict_02,
                      verdict_03,
                      verdict_04,
                      verdict_05,
                      verdict_06,
                      verdict_07,
                      verdict_08,
                      verdict_09,
                      verdict_10,
                      verdict_11,
                      verdict_12,
                      verdict_13,
                      verdict_14,
                      verdict_15,
                      verdict_16,
                      verdict_17,
                      verdict_18,
                      verdict_19,
                      verdict_20,
                      verdict_21,
                      verdict_22,
                      verdict_23,
                      verdict_24,
                      verdict_25,
                      verdict_26,
)
from ._claims_3d import (
                      CLAIMS_3D,
                      evaluate_3d,
                      verdict_3d_01,
                      verdict_3d_02,
                      verdict_3d_03,
                      verdict_3d_04,
                      verdict_3d_05,
                      verdict_3d_06,
                      verdict_3d_07,
                      verdict_3d_08,
                      verdict_3d_09,
)
from ._claims_added import (
                      verdict_27,
                      verdict_28,
                      verdict_29,
                      verdict_30,
                      verdict_31,
                      verdict_32,
                      verdict_33,
                      verdict_34,
                      verdict_35,
                      verdict_36,
                      verdict_37,
                      verdict_38,
                      verdict_39,
)
from ._document import now_iso, write_report, write_report_3d
from ._verdict import AGREES, DISAGREES, NOT_MEASURED, PARTLY, Verdict

__all__ = ["Verdict", "CLAIMS", "evaluate", "write_report", "AGREES", "PARTLY", "DISAGREES",
           "NOT_MEASURED", "verdict_01", "verdict_02", "verdict_03", "verdict_04", "verdict_05",
           "verdict_06", "verdict_07", "verdict_08", "verdict_09", "verdict_10", "verdict_11",
           "verdict_12", "verdict_13", "verdict_14", "verdict_15", "verdict_16", "verdict_17",
           "verdict_18", "verdict_19", "verdict_20", "verdict_21", "verdict_22", "verdict_23",
           "verdict_24", "verdict_25", "verdict_26", "verdict_27", "verdict_28", "verdict_29",
           "verdict_30", "verdict_31", "verdict_32", "verdict_33", "verdict_34", "verdict_35",
           "verdict_36", "verdict_37", "verdict_38", "verdict_39", "CLAIMS_3D", "evaluate_3d",
           "write_report_3d",
           "verdict_3d_01", "verdict_3d_02", "verdict_3d_03", "verdict_3d_04", "verdict_3d_05",
           "verdict_3d_06", "verdict_3d_07", "verdict_3d_08", "verdict_3d_09", "figure_checks", "now_iso",
           "CONDITION_LIMIT", "conditioned_excess"]
