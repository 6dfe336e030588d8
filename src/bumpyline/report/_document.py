"""The writer of the report: a small document model rendered as Markdown and as self-contained
HTML (figures embedded as base64 PNG, readable offline), and the 2D report (`write_report`:
report.md, report.html, claims.json) and the 3D one (`write_report_3d`)."""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._json import jsonable
from ..phase import DEFAULT_PLATEAU_RATE
from ._claims import figure_checks
from ._verdict import AGREES, DISAGREES, NOT_MEASURED, PARTLY, Verdict


class _Doc:
    """A small document model rendered both as Markdown and as self-contained HTML."""

    def __init__(self):
        self.blocks: list[tuple] = []

    def h(self, level, text, anchor=None):
        self.blocks.append(("h", level, text, anchor))

    def p(self, text):
        self.blocks.append(("p", text))

    def ul(self, items):
        items = [i for i in items if i]
        if items:
            self.blocks.append(("ul", items))

    def table(self, header, rows):
        self.blocks.append(("table", header, rows))

    def img(self, path, alt):
        self.blocks.append(("img", str(path), alt))

    def markdown(self) -> str:
        out = []
        for b in self.blocks:
            kind = b[0]
            if kind == "h":
                out.append("#" * b[1] + " " + b[2])
            elif kind == "p":
                out.append(b[1])
            elif kind == "ul":
                out.append("\n".join(f"- {i}" for i in b[1]))
            elif kind == "table":
                cells = lambda r: "| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |"  # noqa: E731
                out.append("\n".join([cells(b[1]), "|" + "---|" * len(b[1])]
                                     + [cells(r) for r in b[2]]))
            elif kind == "img":
                out.append(f"![{b[2]}]({os.path.basename(b[1])})")
        return "\n\n".join(out) + "\n"

    def html(self, title: str) -> str:
        esc = html.escape
        body = []
        for b in self.blocks:
            kind = b[0]
            if kind == "h":
                a = f' id="{esc(b[3])}"' if b[3] else ""
                body.append(f"<h{b[1]}{a}>{esc(b[2])}</h{b[1]}>")
            elif kind == "p":
                body.append(f"<p>{_inline(b[1])}</p>")
            elif kind == "ul":
                body.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in b[1]) + "</ul>")
            elif kind == "table":
                head = "".join(f"<th>{esc(str(c))}</th>" for c in b[1])
                rows = "".join("<tr>" + "".join(f"<td{_cls(c)}>{_inline(str(c))}</td>" for c in r)
                               + "</tr>" for r in b[2])
                body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif kind == "img":
                try:
                    data = base64.b64encode(Path(b[1]).read_bytes()).decode("ascii")
                    body.append(f'<figure><img alt="{esc(b[2])}" src="data:image/png;base64,'
                                f'{data}"><figcaption>{esc(b[2])}</figcaption></figure>')
                except OSError:
                    body.append(f"<p><em>missing image {esc(b[1])}</em></p>")
        css = ("body{font-family:system-ui,sans-serif;max-width:60em;margin:2em auto;padding:0 1em;"
               "line-height:1.45;color:#222}table{border-collapse:collapse;margin:1em 0;"
               "font-size:90%}td,th{border:1px solid #ccc;padding:.3em .5em;vertical-align:top}"
               "th{background:#f2f2f2}img{max-width:100%}figure{margin:1em 0}figcaption{color:#555;"
               "font-size:90%}td.agrees{background:#e6f4e6}td.partly{background:#fff4d6}"
               "td.disagrees{background:#fbe1e1}td.notmeasured{background:#eee}"
               "code{background:#f4f4f4;padding:0 .2em}")
        return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                f"<title>{esc(title)}</title><style>{css}</style></head><body>\n"
                + "\n".join(body) + "\n</body></html>\n")


def _cls(c) -> str:
    return {AGREES: ' class="agrees"', PARTLY: ' class="partly"', DISAGREES: ' class="disagrees"',
            NOT_MEASURED: ' class="notmeasured"'}.get(str(c), "")


def _inline(text: str) -> str:
    """Escape, then turn `code` and **bold** into HTML."""
    import re

    t = html.escape(text)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    t = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", t)
    return t


def _fmt_seconds(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    if s < 120:
        return f"{s:.0f} s"
    return f"{s / 60:.1f} min"


def _beyond_return_map(doc, data: Mapping[str, Any]) -> None:
    """The "Beyond the paper" section of the return map (`bumpyline.dynamics`): theta_BC
    predicted from the period-1 orbit beside theta_BC measured, each number computed."""
    def f(x):
        return "—" if x is None or not math.isfinite(x) else f"{x:.4g}"

    doc.h(2, "Beyond the paper: the return map and theta_BC", "beyond-return-map")
    doc.p("The paper (sec. V) leaves theta_BC without theory for e_n > 0. Here the periodic "
          "orbit of the section map (the state above each line-ball top) is followed up in "
          "sin theta by Newton continuation until it loses stability or ceases to exist "
          "(docs/dynamics.md); theta_BC measured is the first inclination of the diagram's grid "
          "where the phase search's B/C criterion (bumpyline.phase.PlateauOnset) holds for its "
          "long run.")
    rows = []
    for row in data["table"]:
        m, p = row["measured"], row["predicted"]
        ratio = p / m if math.isfinite(m) and math.isfinite(p) and m > 0 else math.nan
        rows.append([f"{row['phi']:g}", f"{row['e_n']:g}", f(m), f(p), f(ratio),
                     row["how"] if len(row["how"]) < 40 else "no stable orbit",
                     f(row["period1_end"])])
    doc.table(["Phi", "e_n", "sin theta_BC measured", "period-1 orbit lost", "ratio", "how",
               "long runs period 1 up to"], rows)
    ratios = [r["predicted"] / r["measured"] for r in data["table"]
              if math.isfinite(r["predicted"]) and math.isfinite(r["measured"]) and r["measured"] > 0]
    if ratios:
        doc.p(f"The loss of the period-1 orbit predicts theta_BC poorly: it happens at "
              f"{min(ratios):.2f}-{max(ratios):.2f} times the measured sin theta_BC (median "
              f"{float(np.median(ratios)):.2f}). Between the two the motion stays bounded "
              "(regime B) but is no longer periodic: theta_BC is not a local bifurcation of the "
              "orbit.")


def _beyond_coexisting(doc, basins: Mapping[str, Any] | None,
                       hysteresis: Mapping[str, Any] | None) -> None:
    """The "Beyond the paper" section of coexisting states (`bumpyline.dynamics.basins`,
    `hysteresis`): each number computed from the data."""
    if not basins and not hysteresis:
        return
    doc.h(2, "Beyond the paper: coexisting states, stop and start", "beyond-coexisting")
    if basins:
        from ..figures import beyond_basins

        doc.p("Basins (docs/dynamics.md, \"Coexisting states: basins\"): launches over "
              "v_x0 / v̄ and spin at fractions of theta_BC, each classified by its own "
              "run's summary with the coexistence criterion of theta_2.")
        doc.ul(beyond_basins.measured(basins))
    if hysteresis:
        def f(x):
            return "—" if not math.isfinite(x) else f"{x:.4f}"

        doc.p("Stop and start (docs/dynamics.md, \"Stop and start\"): a ball at rest in a valley "
              "starts above sin theta_start = (1 + epsilon) / (Phi + 1) (statics); a moving "
              "ball stops below theta_AB.")
        rows = [[f"{h.base.phi:g}", f(h.sin_start), f"{f(h.start_bracket[0])}-{f(h.start_bracket[1])}",
                 f"{f(h.stop_bracket[0])}-{f(h.stop_bracket[1])}", f(h.sin_theta_AB),
                 f"{h.sin_start_simulated / h.sin_stop:.3g}"] for h in hysteresis["results"]]
        doc.table(["Phi", "start, statics", "start from rest (simulated)", "stop, ramp down",
                   "theta_AB (phase)", "start / stop"], rows)
        hs = hysteresis["results"]
        ratios = [h.sin_start_simulated / h.sin_stop for h in hs]
        above = sum(h.sin_start > h.sin_theta_BC for h in hs if math.isfinite(h.sin_theta_BC))
        known = sum(math.isfinite(h.sin_theta_BC) for h in hs)
        doc.p(f"A ball at rest needs {min(ratios):.3g}-{max(ratios):.3g} times the inclination "
              f"at which a moving ball stops. The start angle lies above theta_BC at {above} of "
              f"the {known} Phi with a theta_BC: there a ball that starts from rest does not "
              "reach a steady state.")


def _theta_bc_definitions(doc, figures: Mapping[str, Mapping[str, Any]]) -> None:
    """The section on the two definitions of theta_BC: the paper's one angle against the
    project's theta_2 and theta_BC, each number from the phase searches and Fig. 2's curves."""
    d4 = (figures.get("4") or {}).get("data")
    if not d4:
        return
    from ._claims import THETA_BC_USE

    t0 = d4["tables"].get("ε = 0")
    d2 = (figures.get("2") or {}).get("data") or {}
    doc.h(2, "Two angles where the paper has one: theta_2 and theta_BC", "theta-bc")
    doc.p("The paper defines a single theta_BC: \"At the inclination angle where the velocity "
          "suddenly shoots up, the behaviour changes qualitatively. The fluctuations of v_x "
          "increase significantly, and the behaviour of the ball now depends on the initial "
          "velocity\" (sec. III.A). It is at once the jump of v̄ and the onset of launch "
          "dependence. Our phase searches find these to be two angles: theta_2, where some "
          "launch first ends in another state than the slow ones (launch dependence), and "
          "theta_BC, where the settled launches first fly over whole line balls regularly (the "
          "flying plateau, where v̄ jumps and stays roughly constant). This is a finding: "
          "where they differ, the paper's one angle is two.")
    rows, gaps, nearer = [], [], []
    jumps = d2.get("jumps", {})
    for i, phi in enumerate(t0["phi"]):
        bc, e_bc = float(t0["sin_theta_BC"][i]), float(t0["sin_theta_BC_err"][i])
        co = bool(t0["coexistence"][i])
        t2 = float(t0["sin_theta_2"][i]) if co else bc
        e2 = float(t0["sin_theta_2_err"][i]) if co else e_bc
        apart = co and math.isfinite(t2) and math.isfinite(bc) and bc - t2 > e2 + e_bc
        if apart:
            gaps.append((float(phi), t2, bc))
        jw = jumps.get(float(phi), {}).get("where") if jumps else None
        jw = np.asarray(jw, float) if jw is not None else np.empty(0)
        jw = jw[np.isfinite(jw)]
        jtxt = "—"
        if len(jw) and math.isfinite(bc) and math.isfinite(t2):
            m = float(np.median(jw))
            near_bc = abs(m - bc) <= abs(m - t2)
            if apart:
                nearer.append(near_bc)
            jtxt = f"{m:.4f} (nearer {'theta_BC' if near_bc else 'theta_2'})"
        rows.append([f"{phi:g}", f"{t2:.4f} ± {e2:.4f}" if co else "= theta_BC",
                     f"{bc:.4f} ± {e_bc:.4f}",
                     "yes" if apart else "no (within the brackets)", jtxt])
    doc.table(["Phi", "sin theta_2 (launch dependence)", "sin theta_BC (flying plateau)",
               "apart beyond the brackets", "largest rise of v̄ (median over the launches)"],
              rows)
    if gaps:
        doc.p("theta_2 lies below theta_BC beyond both brackets at " + ", ".join(
            f"Phi = {p:g} ({a:.3f} against {b:.3f}, {b / a:.2f} x)" for p, a, b in gaps)
            + ": between the two some launch ends in another state than the slow ones.")
    else:
        doc.p("theta_2 and theta_BC coincide within the brackets at every Phi searched.")
    if nearer:
        doc.p(f"Where the two lie apart and Fig. 2 has a curve, the launches' largest rise of v̄ "
              f"lies nearer theta_BC than theta_2 at {sum(nearer)} of {len(nearer)} Phi: "
              + ("the paper's jump is our theta_BC, while its launch dependence starts at our "
                 "theta_2, below it." if sum(nearer) * 2 > len(nearer) else
                 "the paper's jump sits rather at our theta_2, with its launch dependence."))
    doc.p("Fig. 4 shows both: theta_BC as open markers, the band from theta_2 up to theta_BC "
          "as a shaded bar at each Phi where some launch ends in another state.")
    f4 = figures.get("4") or {}
    for path in f4.get("files", []):
        if str(path).endswith(".png"):
            doc.img(path, "fig04 (theta_AB, theta_BC and the band from theta_2 to theta_BC)")
    doc.p("Which angle each claim uses:")
    doc.ul([f"Claim {n}: {use}" for n, use in THETA_BC_USE.items()])


def _report_head(title: str, verdicts: Sequence[Verdict], meta: Mapping[str, Any]):
    """A report's document opened with its `title` and the paragraph on how it was made
    (mode, wall time, runs computed and cached, store, versions), the verdicts by claim number
    and the count of each verdict."""
    doc = _Doc()
    doc.h(1, title)
    doc.p(f"Mode **{meta.get('mode', '?')}**; wall time "
          f"**{_fmt_seconds(meta.get('wall_time', math.nan))}** on {meta.get('cores', '?')} "
          f"cores ({meta.get('executor', 'processes')}); {meta.get('runs_computed', '?')} runs "
          f"computed, {meta.get('runs_cached', '?')} taken from the store "
          f"`{meta.get('store', '?')}`; started {meta.get('started', '?')}; bumpyline "
          f"{meta.get('version', '?')}, model version {meta.get('model_version', '?')}.")
    by_num = {v.number: v for v in verdicts}
    counts = {k: sum(v.verdict == k for v in verdicts) for k in (AGREES, PARTLY, DISAGREES,
                                                                  NOT_MEASURED)}
    return doc, by_num, counts


def write_report(outdir, figures: Mapping[str, Mapping[str, Any]], verdicts: Sequence[Verdict],
                 meta: Mapping[str, Any]) -> dict[str, Path]:
    """Write OUTDIR/report.md, report.html and claims.json.

    Parameters
    ----------
    figures : key -> {"module": module, "data": dict, "files": [paths], "seconds": float}
        In the order they should appear (`bumpyline.figures.FIGURES`).
    verdicts : the output of `evaluate`.
    meta : mode ("quick"/"full"), integrator, wall_time (s), workers, store, runs (requested,
        computed), started (ISO time), version, command.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    title = "bumpyline: reproduction of Dippel, Batrouni & Wolf, PRE 54, 6845 (1996)"
    doc, by_num, counts = _report_head(title, verdicts, meta)
    hist = [h for h in meta.get("history") or [] if h.get("runs_computed")]
    if hist:
        doc.p("Earlier reproduces into this directory that computed runs: " + "; ".join(
            f"{h.get('started', '?')}, {h.get('mode', '?')}, {h.get('integrator', '?')}: "
            f"{_fmt_seconds(h.get('wall_time', math.nan))}, {h.get('runs_computed')} runs computed "
            f"(model version {h.get('model_version', '?')})" for h in hist) + ".")
    if meta.get("run_seconds"):
        doc.p(f"The runs themselves took {_fmt_seconds(meta['run_seconds'])} of processor time "
              "when they were computed (the sum of their wall times, cached runs included): "
              "the cost of building this report from an empty store, before parallelism.")
    st = meta.get("stages") or {}
    if st:
        doc.p("Wall time by stage: " + ", ".join(f"{k} {_fmt_seconds(v)}" for k, v in st.items())
              + " (runs: the planned runs in one parallel batch; phase boundaries: the adaptive "
                "searches; figures: analysis and plotting).")
    doc.p(f"Of the paper's {len(verdicts)} claims: {counts[AGREES]} agree, {counts[PARTLY]} agree in part, "
          f"{counts[DISAGREES]} disagree, {counts[NOT_MEASURED]} not measured. Every verdict is "
          "computed from the runs by `bumpyline.report` with the criterion shown beside it.")
    integ = meta.get("integrator", "hybrid")
    integ_text = (
        "Integrator: **hybrid** (exact free flights, Gear inside contacts at the scenario's dt), "
        "about 10x faster than constant-timestep Gear and, per its validation, within 0.5 % of "
        "converged Gear on v̄ and on the impact-angle distributions"
        if integ == "hybrid" else f"Integrator: **{integ}** at the derived timestep")
    dtd = (figures.get("dt") or {}).get("data")
    if dtd and integ == "hybrid":
        integ_text += (f"; measured here (study of dt below): hybrid against Gear at dt = t_c/"
                       f"{int(max(dtd['divisors']))}, inside region B, "
                       f"{100 * dtd['hybrid_vs_gear']:+.2f} %")
    doc.p(integ_text + ". `bumpyline reproduce --integrator gear` uses the paper's integrator. "
          "All other parameters are the paper's (k_n = 2e6 N/m, gamma_s = 100 kg/s, mu = 0.13, "
          "r = 5 mm, rho = 7800 kg/m^3, e_n = 0.7 unless stated); the launch is just in contact "
          "on top of a line ball with v_y = 0 and the preset's launch velocities v_x "
          f"({meta.get('launches', '?')} m/s).")
    if meta.get("resolution"):
        doc.p(meta["resolution"])

    d4 = (figures.get("4") or {}).get("data")
    if d4:
        t0 = d4["tables"].get("ε = 0")
        doc.h(2, "Phase boundaries (every figure and claim uses these)", "boundaries")
        doc.p(f"`bumpyline.phase` on the regular line (epsilon = 0), launches "
              f"{', '.join(f'{v:g}' for v in d4['launches'])} m/s, {d4['line_balls']} line "
              f"balls (theta_BC's bracket checked and bisected on "
              f"{d4.get('bc_line_balls', d4['line_balls'])}: the flying state can set in after "
              "a hundred line balls; docs/sweeps.md, \"Line length\"), "
              f"resolution {d4['resolution']:g} in sin theta (docs/sweeps.md, "
              "\"Criteria\"): theta_AB where a steady state first exists, theta_BC where the "
              "settled launches first fly over whole line balls regularly (at least "
              f"{DEFAULT_PLATEAU_RATE:g} such flights per line ball), theta_2 where some launch "
              "first ends in another state than the slow ones.")
        rows = []
        for i, phi in enumerate(t0["phi"]):
            co = bool(t0["coexistence"][i])
            rows.append([f"{phi:g}", f"{t0['sin_theta_AB'][i]:.4f} ± {t0['sin_theta_AB_err'][i]:.4f}",
                         f"{t0['sin_theta_BC'][i]:.4f} ± {t0['sin_theta_BC_err'][i]:.4f}",
                         (f"{t0['sin_theta_2'][i]:.4f} ± {t0['sin_theta_2_err'][i]:.4f}" if co
                          else "= theta_BC (no launch ends in another state below it)")])
        doc.table(["Phi", "sin theta_AB", "sin theta_BC", "sin theta_2"], rows)

    _theta_bc_definitions(doc, figures)

    doc.h(2, "The claims", "claims")
    doc.p("Each criterion below was written into `bumpyline.report` (the claim's function) "
          "before the runs it judges were computed, quotes the paper's words it tests, and can "
          "fail: tests/test_report.py gives each one made-up data that contradict the claim.")
    doc.table(["#", "claim (paper)", "figure", "measured", "criterion", "verdict"],
              [[v.number, v.claim, v.figure, v.measured, v.criterion, v.verdict]
               for v in verdicts])
    dis = [v for v in verdicts if v.verdict in (PARTLY, DISAGREES) and v.note]
    doc.h(2, "Where we disagree", "disagree")
    from ._claims import DISAGREEMENT_KIND, PAPER_FINDING

    doc.p("Each disagreement says what it is: a finding about the paper (our measurement, "
          "converged where it matters, says otherwise) or a limit of our measurement (what "
          "the quick form does not resolve), and why.")
    items = []
    for v in dis:
        kind, why = DISAGREEMENT_KIND.get(v.number, ("unclassified", ""))
        items.append(f"Claim {v.number} ({v.verdict}; **{kind}**" + (f": {why}" if why else "")
                     + f"): {v.note}")
    datas = {k: f.get("data") for k, f in figures.items()}
    for key in ("7", "9", "10"):
        d = datas.get(key)
        if d:
            for line in figure_checks(key, d, datas):
                if line.startswith("Differs"):
                    items.append(f"Fig. {key} (**{PAPER_FINDING}**: the paper's inclinations "
                                 f"against our phase diagram): {line[len('Differs: '):]}")
    doc.ul(items or ["No disagreement found."])

    _figure_sections(doc, figures, by_num, "Paper's parameters", "The paper reports",
                     lambda key, data: figure_checks(key, data, datas))

    bif = (figures.get("bifurcation") or {}).get("data")
    if bif:
        _beyond_return_map(doc, bif)
    _beyond_coexisting(doc, (figures.get("basins") or {}).get("data"),
                       (figures.get("hysteresis") or {}).get("data"))

    doc.h(2, "How this was made", "method")
    doc.ul([
        f"Command: `{meta.get('command', 'bumpyline reproduce')}`.",
        "Every run goes through `bumpyline.sweep.run_scenarios` and is kept in the SQLite store; "
        "a second `reproduce` with the same store takes every run from it.",
        "Regions on the sin theta grids are classified with the criteria of `bumpyline.phase`: "
        "an inclination is moving if some launch settles in a steady state B, on the plateau "
        "(theta_BC and above) if most settled launches fly over whole line balls at least "
        f"{DEFAULT_PLATEAU_RATE:g} times per line ball, coexisting if "
        "some launch ends in another state than the slowest settled one.",
        "A run is stopped as a runaway only at a flight no ball could make without having "
        "doubled its launch speed; a fast launch that brakes is B once settled, with its "
        "braking distance (`transient_balls`); one still braking at the end of its line is not "
        "settled and takes no part in v̄ (docs/model.md, \"Regimes\").",
        "Impact statistics use the steady part of each run (after its transient, found by the "
        "settle test on the windowed v_x).",
        "Peak finding (Figs. 7, 8): see docs/figures.md and `bumpyline.figures._common.find_angle_peaks`.",
    ])
    md = doc.markdown()
    paths = {"md": outdir / "report.md", "html": outdir / "report.html",
             "json": outdir / "claims.json"}
    paths["md"].write_text(md, encoding="utf-8")
    paths["html"].write_text(doc.html(title), encoding="utf-8")
    claims_json = jsonable({"meta": meta, "claims": [v.to_dict() for v in verdicts]})
    paths["json"].write_text(json.dumps(claims_json, indent=2, allow_nan=False), encoding="utf-8")
    return paths


def now_iso() -> str:
    return _dt.datetime.now().astimezone().isoformat(timespec="seconds")

def write_report_3d(outdir, figures: Mapping[str, Mapping[str, Any]],
                    verdicts: Sequence[Verdict], meta: Mapping[str, Any]) -> dict[str, Path]:
    """Write the 3D part of the report: OUTDIR/report3d.md, report3d.html and claims3d.json
    (the arguments as for `write_report`, with the 3D figures and `evaluate_3d`'s verdicts)."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    title = ("bumpyline, the 3D part: a sphere on a rough inclined plane (Dippel, Batrouni & "
             "Wolf, PRE 56, 3645 (1997), and the experiments)")
    doc, by_num, counts = _report_head(title, verdicts, meta)
    if meta.get("run_seconds"):
        doc.p(f"The runs took {_fmt_seconds(meta['run_seconds'])} of processor time when they "
              "were computed (the sum of their wall times).")
    st = meta.get("stages") or {}
    if st:
        doc.p("Wall time by stage: " + ", ".join(f"{k} {_fmt_seconds(v)}" for k, v in st.items())
              + ".")
    doc.p(f"Of the {len(verdicts)} claims: {counts[AGREES]} agree, {counts[PARTLY]} agree in "
          f"part, {counts[DISAGREES]} disagree, {counts[NOT_MEASURED]} not measured. Each "
          "criterion was written down before the runs (`bumpyline.report.verdict_3d_01` ...; "
          "docs/plane.md, \"The 3D study\") and could have refuted the claim.")
    if meta.get("resolution"):
        doc.p(meta["resolution"])
    doc.h(2, "The claims", "claims")
    doc.table(["#", "claim", "figure", "measured", "verdict"],
              [[v.number, v.claim, v.figure, v.measured, v.verdict] for v in verdicts])
    doc.h(2, "Where the 3D model disagrees, or agrees in part", "disagree")
    doc.ul([f"Claim {v.number} ({v.verdict}): {v.note}" for v in verdicts
            if v.verdict in (PARTLY, DISAGREES) and v.note] or ["No disagreement found."])
    _figure_sections(doc, figures, by_num, "Parameters", "Reported")
    doc.h(2, "How this was made", "method")
    doc.ul([
        f"Command: `{meta.get('command', 'bumpyline reproduce --3d')}`.",
        "Every run is a `Scenario(geometry=\"plane\", ...)` through "
        "`bumpyline.sweep.run_scenarios`, kept in the SQLite store; a second call reuses it.",
        "A parameter point combines several launches, each on its own plane (seed k of the "
        "dense disordered plane, orientation alpha_k of a lattice, away from the grooves) and "
        "lateral offset y0: region B when at least half are in regime B; v̄_x, D_x, D_y are "
        "means over the B launches, with the larger of their scatter (the spread between "
        "planes) and their batch-means errors.",
        "The 1997 abstract's claims (2-6) and the experiments' stopping law (9) are judged on "
        "the dense disordered plane; the same rule on the lattice is shown beside.",
        "Velocity laws: the line through the origin, the line with an offset and the square "
        "root fitted to the same points, compared by AICc (AIC, BIC and 95 % intervals in the "
        "figure's data; a bounded fit is reported as bounded).",
        "Regimes are the 2D rules (`bumpyline.analysis.measure`); a flight higher than "
        "runaway_hop R above R + r is a runaway (C).",
        "Phase boundaries: `bumpyline.phase` with the 2D criteria on the plane's runs.",
    ])
    paths = {"md": outdir / "report3d.md", "html": outdir / "report3d.html",
             "json": outdir / "claims3d.json"}
    paths["md"].write_text(doc.markdown(), encoding="utf-8")
    paths["html"].write_text(doc.html(title), encoding="utf-8")
    paths["json"].write_text(json.dumps(jsonable({"meta": meta, "claims": [v.to_dict()
                                                                         for v in verdicts]}),
                                        indent=2, allow_nan=False), encoding="utf-8")
    return paths


def _figure_sections(doc, figures: dict, by_num: dict, parameters: str, reports: str,
                     checks=None) -> None:
    """The report's "The figures" part: for each figure its parameters, what the paper reports,
    what we measured (with `checks(key, data)`'s lines, if given), its files and the verdicts
    of its claims."""
    doc.h(2, "The figures", "figures")
    for key, fig in figures.items():
        mod, data = fig["module"], fig.get("data")
        doc.h(3, mod.TITLE, f"fig-{key}")
        doc.p(f"**{parameters}:** {mod.CAPTION}")
        doc.p(f"**{reports}:** {mod.PAPER}")
        if data is not None:
            doc.p("**We measured:**")
            doc.ul(mod.measured(data) + (checks(key, data) if checks else []))
        for path in fig.get("files", []):
            if str(path).endswith(".png"):
                doc.img(path, f"{Path(path).stem} ({mod.TITLE})")
            elif str(path).endswith(".gif"):
                doc.p(f"Animation: `{Path(path).name}` (beside this report).")
        claims = [by_num[c] for c in mod.CLAIMS if c in by_num]
        if claims:
            doc.p("**Verdict:**")
            doc.ul([f"Claim {v.number} — {v.verdict}: {v.measured}. Criterion: {v.criterion}."
                    + (f" {v.note}" if v.note else "") for v in claims])
        if "seconds" in fig:
            doc.p(f"Built in {fig['seconds']:.1f} s.")
