"""``pde-search looks LOG --plan PLAN --last-seen T``: a flight log -> its looks, against a plan."""
from __future__ import annotations

import json
import sys

import numpy as np

from ...errors import InvalidParameter
from ...geo import LocalFrame
from ...model.problem import Problem
from .clock import utc_seconds
from .flown import flown_looks
from .read import read_log


def plan_context(doc) -> tuple[LocalFrame, Problem]:
    """The plan GeoJSON's frame (``plan.frame``) and problem (``plan.problem``)."""
    plan = doc.get("plan") if isinstance(doc, dict) else None
    if not isinstance(plan, dict):
        raise InvalidParameter("plan", "must be a plan GeoJSON with a top-level 'plan' member")
    frame, problem = plan.get("frame"), plan.get("problem")
    if not isinstance(frame, dict) or "anchor_lat" not in frame:
        raise InvalidParameter("plan.frame", "missing: the plan has no geographic frame")
    if not isinstance(problem, dict):
        raise InvalidParameter("plan.problem", "missing: the plan GeoJSON must carry plan.problem")
    try:
        return LocalFrame.from_dict(frame), Problem.from_dict(problem)
    except InvalidParameter:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidParameter("plan.problem", f"cannot be read ({exc})") from None


def looks_command(args) -> int:
    try:
        with open(args.plan) as f:
            doc = json.load(f)
    except (OSError, ValueError) as exc:
        raise InvalidParameter("plan", f"cannot be read as JSON: {exc}") from None
    frame, problem = plan_context(doc)
    last_seen = utc_seconds(args.last_seen, "last_seen")
    start = utc_seconds(args.start, "start") if args.start else last_seen + problem.t_start_s
    planned = start + problem.dt_s * np.arange(1, problem.looks + 1)
    track = read_log(args.log, allow_truncated=args.allow_truncated)
    looks, report = flown_looks(track, frame=frame, camera=problem.camera, last_seen_utc=last_seen,
                                planned_look_times_utc=planned, altitude_m=problem.altitude_m,
                                vehicle=args.vehicle)
    summary = report.to_dict()
    if args.out:
        with open(args.out, "w") as f:
            json.dump({**looks.to_dict(), "ingestion": summary}, f)
            f.write("\n")
    json.dump(summary, sys.stdout, indent=1)
    sys.stdout.write("\n")
    return 0
