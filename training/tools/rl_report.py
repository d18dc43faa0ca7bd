"""Rebuild the residual-policy grid's report; merge its RL arms into a summary.json.

    python -m training.tools.rl_report OUT --runs none-s0 none-s1 none-s2 \
        [--test-episodes 600] [--design pilot] [--merge-into docs/results/feedback/summary.json]
        [--media]
    python -m training.tools.rl_report OUT --runs none-s0 none-s1 --curves-only curves.png

See `training.rl_report` for what the report holds.
"""

from __future__ import annotations

import json
from pathlib import Path

from training.rl_report import merge_into, plot_curves, write_report
from training.tools._cli import parser


def main(argv: list[str] | None = None) -> int:
    ap = parser("training.tools.rl_report", __doc__)
    ap.add_argument("out", type=Path)
    ap.add_argument("--runs", nargs="+", required=True, help="run names, e.g. none-s0")
    ap.add_argument("--test-episodes", type=int, default=600)
    ap.add_argument("--merge-into", type=Path, default=None,
                    help="a feedback summary.json: add the arms, re-render its results.md "
                    "and fall_rates.png")  # fmt: skip
    ap.add_argument("--design", default="pilot",
                    help="the runs' design (rl_grid --preset): names the arms")  # fmt: skip
    ap.add_argument(
        "--media",
        action="store_true",
        help="with --merge-into: also a GIF of (b) and every run on the first test walk (b) "
        "falls in (training.rl_media), recorded in the summary's media",
    )
    ap.add_argument("--monitor-episodes", type=int, default=30)
    ap.add_argument(
        "--b-monitor",
        type=Path,
        default=None,
        metavar="JSON",
        help="with --curves-only: (b)'s monitoring falls from an rl_explore JSON (its pushed "
        "(b) row on the selection seeds, the first --monitor-episodes entries)",
    )
    ap.add_argument(
        "--curves-only",
        type=Path,
        default=None,
        metavar="PNG",
        help="only draw the training curves so far (runs may be unfinished)",
    )
    args = ap.parse_args(argv)
    if args.curves_only is not None:
        b = None
        if args.b_monitor is not None:
            rows = json.loads(args.b_monitor.read_text())["rows"]
            fell = next(r["fell"] for r in rows if r["what"] == "controller (b), pushed")
            b = fell[: args.monitor_episodes]
        plot_curves(args.out, args.runs, args.curves_only, b)
        return 0
    if args.media and args.merge_into is None:
        ap.error("--media needs --merge-into (the GIF goes into that report's media/)")
    summary = write_report(args.out, args.runs, args.test_episodes, args.design)
    if args.merge_into is not None:
        from training.tools.feedback_report import render

        doc = merge_into(summary, args.merge_into)
        if args.media:
            from training.rl_media import write_rl_media

            records = write_rl_media(args.out, args.runs, args.design, args.merge_into.parent)
            kept = [m for m in doc.get("media", []) if m["file"] != records[0]["file"]]
            doc["media"] = kept + records
            args.merge_into.write_text(json.dumps(doc, indent=1))
        render(doc, args.merge_into.parent)
    print(json.dumps(summary["gate"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
