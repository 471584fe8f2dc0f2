"""The command line of a search of several sorties.

- ``pde-search flown PLAN.geojson --out LOOKS.json``: a sortie flown as planned, its predicted looks
  (the same JSON as ``pde-search looks LOG --out``: ``Looks.to_dict()`` + ``ingestion``);
- ``pde-search plan ... --after LOOKS.json [--after LOOKS2.json ...]``: plan the next sortie with
  the earlier sorties' flown looks as its fixed prefix; its GeoJSON gets ``plan.search``
  (:mod:`pde_search.search.geojson`). Every look's ``t_s`` counts from the moment the person was
  last seen, so the next sortie must be planned with the same last-seen time.
"""
from __future__ import annotations

import json
import sys

import numpy as np

from ..errors import InvalidParameter
from ..model.looks import Looks


def load_after(paths: list[str]) -> list[tuple[str, Looks, str]]:
    """(path, looks, source) of each earlier sortie's looks file, in order."""
    out = []
    for path in paths:
        try:
            with open(path) as f:
                d = json.load(f)
            looks = Looks.from_dict(d)
        except OSError as exc:
            raise InvalidParameter("--after", f"cannot read {path}: {exc.strerror}") from None
        except (ValueError, KeyError, TypeError) as exc:
            raise InvalidParameter("--after", f"{path} is not a looks file (pde-search looks/flown --out): {exc}") \
                from None
        source = (d.get("ingestion") or {}).get("source", "looks file") if isinstance(d, dict) else "looks file"
        out.append((path, looks, source))
    return out


def earlier_sorties(after: list[tuple[str, Looks, str]], frame) -> tuple[Looks, list[dict]]:
    """The fixed prefix and the ``earlier`` entries of :func:`pde_search.search.geojson.add_search`
    (the track through each sortie's looks)."""
    earlier = []
    for i, (_path, looks, source) in enumerate(after):
        order = np.argsort(looks.t_s, kind="stable")
        lon, lat = frame.to_lonlat(looks.x_m[order], looks.y_m[order])
        earlier.append({"sortie": i + 1, "looks": len(looks), "source": source,
                        "track": [[float(a), float(b)] for a, b in zip(np.atleast_1d(lon), np.atleast_1d(lat))]})
    return Looks.concat([a[1] for a in after]), earlier


def flown_command(args) -> int:
    """``pde-search flown PLAN.geojson --out LOOKS.json``."""
    from .geojson import predicted_looks

    try:
        with open(args.plan) as f:
            doc = json.load(f)
        looks = predicted_looks(doc)
    except OSError as exc:
        raise InvalidParameter("plan", f"cannot read {args.plan}: {exc.strerror}") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InvalidParameter("plan", f"{args.plan} is not a plan GeoJSON with looks: {exc}") from None
    report = {"source": "the plan's predicted flown looks", "looks": len(looks)}
    text = json.dumps({**looks.to_dict(), "ingestion": report}) + "\n"
    if args.out == "-":
        sys.stdout.write(text)
    else:
        with open(args.out, "w") as f:
            f.write(text)
    print(f"pde-search: {len(looks)} looks flown as planned -> {args.out}", file=sys.stderr)
    return 0
