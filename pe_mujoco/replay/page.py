"""The replay page: one self-contained HTML file (the traces, the script and the style
inline, no network request) that plays one or more replay traces under one scrubber."""

from __future__ import annotations

import html
import json
from importlib import resources
from typing import Any

from ..video.palette import (
    ARROW_GAIN,
    ARROW_MAX,
    EVADER_COLOUR,
    NEUTRAL_COLOUR,
    ROLE_COLOURS,
    TOTAL_COLOUR,
    TOTAL_MIN,
)

STYLE = """
body { font: 13px sans-serif; margin: 12px; color: #222; background: #fafafa; }
#controls { margin: 8px 0; display: flex; gap: 8px; align-items: center; flex-wrap: wrap; }
#scrub { width: 420px; }
#main { display: flex; gap: 16px; align-items: flex-start; }
#arenas { display: flex; gap: 16px; }
.arena canvas { display: block; border: 1px solid #ccc; margin-top: 4px; }
.meta { font-weight: bold; max-width: 440px; min-height: 2.6em; }
#side { min-width: 260px; max-width: 340px; }
#side td { padding: 1px 6px; vertical-align: top; }
#legend span { margin-right: 8px; }
"""

BODY = """
<h2>{title}</h2>
<div id="controls">
 <button id="back" title="step back (←)">◀ step</button>
 <button id="play" title="play / pause (space)">play</button>
 <button id="forward" title="step forward (→)">step ▶</button>
 <input id="scrub" type="range" min="0" value="0" step="1">
 <span id="clock"></span>
 <label>speed <select id="speed"><option value="0.25">¼×</option><option value="0.5">½×</option>
 <option value="1" selected>1×</option><option value="2">2×</option><option value="4">4×</option>
 </select></label>
 <label><input id="sensing" type="checkbox"> sensing discs</label>
 <label><input id="trails" type="checkbox"> trails</label>
</div>
<div id="legend"></div>
<div id="main"><div id="arenas"></div><div id="side"></div></div>
"""


def _json(data: Any) -> str:
    """JSON safe inside a ``<script>`` element."""
    return json.dumps(data, separators=(",", ":")).replace("</", "<\\/")


def colours() -> dict[str, Any]:
    """The videos' colours and arrow scale (``video.palette``), for the page's script."""
    return {"heads": {h: rgb for h, (_, rgb) in ROLE_COLOURS.items()},
            "labels": {h: label for h, (label, _) in ROLE_COLOURS.items()},
            "evader": EVADER_COLOUR, "neutral": NEUTRAL_COLOUR, "total": TOTAL_COLOUR,
            "gain": ARROW_GAIN, "max": ARROW_MAX, "total_min": TOTAL_MIN}


def replay_html(traces: list[dict[str, Any]]) -> str:
    """The page of ``traces`` (``replay.trace.record_replay``; two for a comparison)."""
    if not traces:
        raise ValueError("a replay page needs at least one trace")
    script = resources.files(__package__).joinpath("page.js").read_text(encoding="utf-8")
    title = " vs ".join(f"{t['meta']['policy']} ({t['meta']['label']})" for t in traces)
    m = traces[0]["meta"]
    title = html.escape(f"{m['scenario']} · seed {m['seed']} · {title}")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{title}</title><style>{STYLE}</style></head><body>"
            + BODY.format(title=title)
            + f'<script type="application/json" id="trace-data">{_json(traces)}</script>'
            + f'<script type="application/json" id="colour-data">{_json(colours())}</script>'
            + f"<script>{script}</script></body></html>\n")
