#!/usr/bin/env python3
"""Drives the `place --serve` page in headless Chromium as a person would: chooses the keyframe,
drags the rectangle, clicks the object's origin, its heading and the two ends of a known
length, types the length, presses Save and waits for the answer; then writes JSON with the
status line, the equivalent flags the page shows, console errors, the canvas rectangle and a
screenshot.

usage: place_in_chromium.py URL PLAN.json OUT.json OUT.png
PLAN: {"keyframe": K, "rect": [x, y, w, h], "at": [u, v], "toward": [u, v],
       "length": [u1, v1, u2, v2], "metres": M} in keyframe pixels.
Exit codes: 0 done (the caller judges the result), 2 Chromium missing or failed to start.
"""

import json
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../../volume/tests/browser"))
from devtools import ChromiumMissing, chromium_page, errors_of, screenshot  # noqa: E402


def value(page, expression):
    return page.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)["result"].get("value")


def wait_until(page, expression, timeout_s):
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        if value(page, expression):
            return True
        time.sleep(0.1)
    return False


def mouse(page, kind, x, y):
    page.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left",
              buttons=0 if kind == "mouseReleased" else 1, clickCount=1)


def click(page, x, y):
    mouse(page, "mousePressed", x, y)
    mouse(page, "mouseReleased", x, y)


def click_element(page, selector):
    r = value(page, "(() => { const r = document.querySelector(%s).getBoundingClientRect();"
                    " return [r.left + r.width / 2, r.top + r.height / 2]; })()" % json.dumps(selector))
    click(page, *r)


def main():
    url, plan_path, out_json, out_png = sys.argv[1:5]
    plan = json.load(open(plan_path))
    try:
        with chromium_page(window=(1300, 900)) as page:
            page.call("Page.navigate", url=url)
            loaded = page.wait_for("Page.loadEventFired", 60)
            ready = "document.getElementById('keyframe').options.length > 0"
            assert wait_until(page, ready, 30), "the page never listed the keyframes"
            value(page, "(() => { const s = document.getElementById('keyframe'); s.value = '%d';"
                        " s.dispatchEvent(new Event('change')); })()" % plan["keyframe"])
            shown = "picture.complete && picture.src.endsWith('%06d.png') && canvas.width === s.width" % plan["keyframe"]
            assert wait_until(page, shown, 30), "the keyframe picture never showed"
            box = value(page, "(() => { const r = canvas.getBoundingClientRect(); return [r.left, r.top, r.width, r.height]; })()")
            w, h = value(page, "[s.width, s.height]")

            def at(u, v):
                return box[0] + (u + 0.5) / w * box[2], box[1] + (v + 0.5) / h * box[3]

            x, y, rw, rh = plan["rect"]
            click_element(page, "#mode-rect")
            mouse(page, "mousePressed", *at(x, y))
            for k in range(1, 6):
                mouse(page, "mouseMoved", *at(x + rw * k / 5, y + rh * k / 5))
            mouse(page, "mouseReleased", *at(x + rw, y + rh))
            click_element(page, "#mode-at")
            click(page, *at(*plan["at"]))
            click_element(page, "#mode-toward")
            click(page, *at(*plan["toward"]))
            click_element(page, "#mode-length")
            u1, v1, u2, v2 = plan["length"]
            click(page, *at(u1, v1))
            click(page, *at(u2, v2))
            click_element(page, "#metres")
            page.call("Input.insertText", text=str(plan["metres"]))
            click_element(page, "#save-button")
            done = "document.getElementById('status').textContent.startsWith('saved') ||" \
                   " document.getElementById('status').className === 'error'"
            finished = wait_until(page, done, 180)
            assert wait_until(page, "document.getElementById('preview-image').complete", 30)
            result = {
                "loaded": loaded,
                "finished": finished,
                "status": value(page, "document.getElementById('status').textContent"),
                "flags": value(page, "document.getElementById('flags').textContent"),
                "canvas": box,
                "preview_width": value(page, "document.getElementById('preview-image').naturalWidth"),
            }
            screenshot(page, out_png)
            page.call("Runtime.evaluate", expression="0")
            result["errors"] = errors_of(page.events)
            with open(out_json, "w") as f:
                json.dump(result, f)
            return 0
    except ChromiumMissing as e:
        print(e, file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
