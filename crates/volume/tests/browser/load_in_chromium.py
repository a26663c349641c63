#!/usr/bin/env python3
"""Loads an HTML file in headless Chromium (devtools.py) and writes what a browser test needs as
JSON: console errors and uncaught exceptions, the page rectangles (CSS px) of the elements
matching a selector, and a full-page PNG screenshot.

usage: load_in_chromium.py PAGE.html SELECTOR OUT.json OUT.png
Exit codes: 0 done (the caller judges the result), 2 Chromium missing or failed to start.
"""

import json
import os
import sys
import time

from devtools import ChromiumMissing, chromium_page, errors_of, screenshot


def main():
    page_path, selector, out_json, out_png = sys.argv[1:5]
    try:
        with chromium_page() as page:
            page.call("Page.navigate", url="file://" + os.path.abspath(page_path))
            loaded = page.wait_for("Page.loadEventFired", 60)
            time.sleep(0.5)  # let the page's scripts draw
            rects = page.call(
                "Runtime.evaluate",
                expression="JSON.stringify([...document.querySelectorAll(%s)].map(e => {"
                "const r = e.getBoundingClientRect(); return {id: e.id || e.tagName.toLowerCase(),"
                "x: r.left + scrollX, y: r.top + scrollY, w: r.width, h: r.height}; }))" % json.dumps(selector),
                returnByValue=True,
            )["result"]["value"]
            screenshot(page, out_png)
            # Drain what arrived meanwhile.
            page.call("Runtime.evaluate", expression="0")
            with open(out_json, "w") as f:
                json.dump({"loaded": loaded, "errors": errors_of(page.events), "rects": json.loads(rects)}, f)
            return 0
    except ChromiumMissing as e:
        print(e, file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
