#!/usr/bin/env python3
"""Check a `servocell benchmark` report's index.html in headless Chromium.

    scripts/check-benchmark-page.py REPORT_DIR        # REPORT_DIR/index.html
    scripts/check-benchmark-page.py path/to/index.html

Opens the page in headless Chromium, driven through its DevTools protocol
over --remote-debugging-pipe (standard library only: no websocket, no
packages), and fails, printing one line per problem, unless:

  * the page loads with no console error, no uncaught exception, no failed
    resource and no network request (it must be self-contained), and its
    script reports body[data-status="ok"];
  * every law and task name in the results (results.json beside the page,
    else the JSON embedded in the page) appears in the rendered text, and the
    header shows the mode;
  * the leaderboard, summary and runs tables (each one the data has two rows
    or more for) sort: a click on a numeric header sorts it ascending with
    nulls last, a second click descending; the first is a real mouse click
    at the header's place on screen, the others DOM clicks; a text column of
    the summary sorts too; the summary's law filter keeps only that law;
  * every figure's image loads;
  * results.json and the embedded data are the same document (when both).

Exit status: 0 all good, 1 problems found, 2 cannot check (no Chromium, no
page, bad arguments). Chromium is `chromium` (Debian: apt-get install
chromium) or `chromium-browser`; $CHROMIUM or --chromium overrides.
"""

import argparse
import fcntl
import json
import os
import queue
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import urllib.request

PROG = "check-benchmark-page.py"
SORTED_TABLES = ("leaderboard", "summary", "runs")


class CannotCheck(Exception):
    """The check could not run (exit 2)."""


class CdpError(Exception):
    pass


def find_chromium(explicit):
    names = [explicit] if explicit else []
    if os.environ.get("CHROMIUM"):
        names.append(os.environ["CHROMIUM"])
    names += ["chromium", "chromium-browser"]
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    return None


class Browser:
    """Headless Chromium with the DevTools protocol on fds 3 (in) and 4 (out):
    JSON messages, each ended by a NUL byte."""

    def __init__(self, binary, verbose=False):
        self.verbose = verbose
        self.profile = tempfile.mkdtemp(prefix="servocell-page-check-")
        self.log_path = os.path.join(self.profile, "chromium-stderr.log")
        to_r, self.to_w = os.pipe()
        self.from_r, from_w = os.pipe()
        # The child's ends, moved above the low numbers so that putting them
        # on 3 and 4 in the child cannot overwrite one with the other.
        child_in = fcntl.fcntl(to_r, fcntl.F_DUPFD_CLOEXEC, 10)
        child_out = fcntl.fcntl(from_w, fcntl.F_DUPFD_CLOEXEC, 10)
        os.close(to_r)
        os.close(from_w)
        args = [
            binary, "--headless=new", "--no-sandbox", "--disable-gpu",
            "--disable-dev-shm-usage", "--remote-debugging-pipe",
            "--user-data-dir=" + self.profile, "--no-first-run",
            "--no-default-browser-check", "--disable-extensions",
            "--disable-background-networking", "--disable-component-update",
            "--disable-sync", "--disable-default-apps", "--mute-audio",
            "--window-size=1280,900", "about:blank",
        ]
        # A tiny Python wrapper puts the pipe ends on fds 3 and 4 and execs
        # Chromium (subprocess cannot place fds at given numbers itself).
        wrapper = ("import os, sys\n"
                   "i, o = int(sys.argv[1]), int(sys.argv[2])\n"
                   "os.dup2(i, 3); os.dup2(o, 4); os.close(i); os.close(o)\n"
                   "os.execv(sys.argv[3], sys.argv[3:])\n")
        self.log = open(self.log_path, "wb")
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-c", wrapper, str(child_in), str(child_out)] + args,
                stdin=subprocess.DEVNULL, stdout=self.log, stderr=self.log,
                pass_fds=(child_in, child_out))
        finally:
            os.close(child_in)
            os.close(child_out)
        self.queue = queue.Queue()
        self.events = []
        self.next_id = 0
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        buf = bytearray()
        while True:
            try:
                chunk = os.read(self.from_r, 1 << 20)
            except OSError:
                chunk = b""
            if not chunk:
                self.queue.put(None)
                return
            buf += chunk
            while True:
                end = buf.find(b"\0")
                if end < 0:
                    break
                raw = bytes(buf[:end])
                del buf[:end + 1]
                try:
                    self.queue.put(json.loads(raw))
                except ValueError:
                    pass

    def _next(self, deadline):
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError
        try:
            msg = self.queue.get(timeout=left)
        except queue.Empty:
            raise TimeoutError from None
        if msg is None:
            raise CdpError("Chromium exited (its log: %s)" % self.stderr_tail())
        return msg

    def send(self, method, params=None, session=None):
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        data = json.dumps(msg).encode() + b"\0"
        while data:
            n = os.write(self.to_w, data)
            data = data[n:]
        return self.next_id

    def call(self, method, params=None, session=None, deadline=None):
        mid = self.send(method, params, session)
        deadline = deadline or time.monotonic() + 30
        while True:
            msg = self._next(deadline)
            if msg.get("id") == mid:
                if "error" in msg:
                    raise CdpError("%s: %s" % (method, msg["error"].get("message")))
                return msg.get("result", {})
            if "method" in msg:
                self.events.append(msg)

    def wait_event(self, method, deadline):
        for ev in self.events:
            if ev.get("method") == method:
                return ev
        while True:
            msg = self._next(deadline)
            if "method" in msg:
                self.events.append(msg)
                if msg["method"] == method:
                    return msg

    def drain(self, seconds):
        """Collect the events that arrive in the next few seconds."""
        deadline = time.monotonic() + seconds
        try:
            while True:
                msg = self._next(deadline)
                if "method" in msg:
                    self.events.append(msg)
        except TimeoutError:
            pass

    def stderr_tail(self):
        try:
            with open(self.log_path, "rb") as f:
                lines = f.read().decode(errors="replace").strip().splitlines()
            return " | ".join(lines[-3:]) or "empty"
        except OSError:
            return "unreadable"

    def close(self):
        try:
            if self.proc.poll() is None:
                try:
                    self.send("Browser.close")
                except OSError:
                    pass
                try:
                    self.proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
        finally:
            for fd in (self.to_w, self.from_r):
                try:
                    os.close(fd)
                except OSError:
                    pass
            self.log.close()
            if self.verbose:
                with open(self.log_path, "rb") as f:
                    sys.stderr.write(f.read().decode(errors="replace"))
            shutil.rmtree(self.profile, ignore_errors=True)


# ---- the page's data --------------------------------------------------------

EMBED = re.compile(r'<script type="application/json" id="benchmark-data">(.*?)</script>', re.S)


def embedded_data(html):
    m = EMBED.search(html)
    if not m:
        return None, "the page has no <script type=\"application/json\" id=\"benchmark-data\"> block"
    try:
        return json.loads(m.group(1)), None
    except ValueError as e:
        return None, "the page's embedded data is not valid JSON (%s)" % e


def rows(doc, key):
    v = doc.get(key) if isinstance(doc, dict) else None
    return [r for r in v if isinstance(r, dict)] if isinstance(v, list) else []


def names(doc, kind):
    """The law (kind 'law') or task names the results mention."""
    out = []
    defs = rows(doc, kind + "s")
    for r in defs:
        out.append(r.get("name"))
    for table in SORTED_TABLES:
        for r in rows(doc, table):
            out.append(r.get(kind))
    seen = []
    for n in out:
        if isinstance(n, str) and n.strip() and n not in seen:
            seen.append(n)
    return seen


def without_figures(doc):
    return {k: v for k, v in doc.items() if k != "figures"} if isinstance(doc, dict) else doc


# ---- in-page helpers ---------------------------------------------------------

# Installed in the page once it is drawn; the checks call its functions.
HELPERS = r"""
window.__pageCheck = {
  table: function (name) { return document.querySelector('table[data-table="' + name + '"]'); },
  header: function (name, key) {
    var t = this.table(name);
    return t ? t.querySelector('thead th[data-key="' + key + '"]') : null;
  },
  columns: function (name) {
    var t = this.table(name);
    if (!t) return null;
    var ths = Array.prototype.slice.call(t.querySelectorAll('thead th'));
    var self = this;
    return ths.map(function (th, i) {
      return { key: th.getAttribute('data-key'), type: th.getAttribute('data-type'), values: self.values(name, i) };
    });
  },
  values: function (name, index) {
    var t = this.table(name);
    return Array.prototype.map.call(t.querySelectorAll('tbody tr:not(.empty):not(.more)'), function (tr) {
      var td = tr.children[index];
      return td ? td.getAttribute('data-v') : null;
    });
  },
  column: function (name, key) {
    var th = this.header(name, key);
    if (!th) return null;
    var index = Array.prototype.indexOf.call(th.parentNode.children, th);
    return { values: this.values(name, index), sort: th.getAttribute('aria-sort'),
             arrow: getComputedStyle(th.querySelector('.arrow') || th, '::before').content };
  },
  click: function (name, key) { var th = this.header(name, key); th.click(); return this.column(name, key); },
  place: function (name, key) {
    var th = this.header(name, key);
    var d = th.closest('details');
    if (d) d.open = true;
    th.scrollIntoView({ block: 'center', inline: 'center' });
    var r = th.getBoundingClientRect();
    var x = r.left + r.width / 2, y = r.top + r.height / 2;
    var hit = document.elementFromPoint(x, y);
    return { x: x, y: y, hit: !!hit && hit.closest('th') === th };
  },
  textOrder: function (name, key) {
    var c = this.column(name, key);
    var coll = new Intl.Collator(undefined, { numeric: true, sensitivity: 'base' });
    var vs = c.values.filter(function (v) { return v !== ''; });
    for (var i = 1; i < vs.length; i++) if (coll.compare(vs[i - 1], vs[i]) > 0) return vs[i - 1] + ' before ' + vs[i];
    return '';
  },
  filterLaw: function (name) {
    var bar = document.querySelector('[data-filters="' + name + '"]');
    var sel = bar && bar.querySelector('select[data-filter="law"]');
    if (!sel) return { missing: true };
    var total = this.values(name, 0).length;
    var pick = sel.options[1] ? sel.options[1].value : '';
    sel.value = pick;
    sel.dispatchEvent(new Event('change'));
    var c = this.column(name, 'law');
    sel.value = '';
    sel.dispatchEvent(new Event('change'));
    return { pick: pick, values: c ? c.values : null, total: total, after: this.values(name, 0).length };
  }
};
true;
"""


def numeric_order(values, descending=False):
    """'' where the values (data-v strings) are sorted, nulls ('') last;
    else a description of the first pair out of order."""
    seen_null = False
    prev = None
    for i, v in enumerate(values):
        if v == "" or v is None:
            seen_null = True
            continue
        if seen_null:
            return "a value (%s, row %d) after a null" % (v, i + 1)
        try:
            x = float(v)
        except ValueError:
            return "a non-numeric value %r in row %d" % (v, i + 1)
        if prev is not None and (x > prev if descending else x < prev):
            return "%s before %s (row %d)" % (fmt(prev), v, i + 1)
        prev = x
    return ""


def fmt(x):
    return ("%g" % x) if isinstance(x, float) else str(x)


def is_ascending(values):
    return numeric_order(values) == ""


# ---- the check ---------------------------------------------------------------

class Check:
    def __init__(self, browser, session, timeout_at):
        self.b = browser
        self.s = session
        self.deadline = timeout_at
        self.problems = []

    def problem(self, text):
        self.problems.append(" ".join(str(text).split()))

    def js(self, expr):
        r = self.b.call("Runtime.evaluate", {"expression": expr, "returnByValue": True, "awaitPromise": True},
                        self.s, self.deadline)
        if "exceptionDetails" in r:
            d = r["exceptionDetails"]
            desc = (d.get("exception") or {}).get("description") or d.get("text")
            raise CdpError("evaluating %s: %s" % (expr[:60], desc))
        return r.get("result", {}).get("value")

    def mouse_click(self, x, y):
        for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
            p = {"type": kind, "x": x, "y": y}
            if kind != "mouseMoved":
                p.update(button="left", clickCount=1)
            self.b.call("Input.dispatchMouseEvent", p, self.s, self.deadline)

    def sorts(self, name, n_rows, real_click):
        cols = self.js("__pageCheck.columns(%s)" % json.dumps(name))
        if cols is None:
            self.problem("the %s table is missing (the results have %d %s rows)" % (name, n_rows, name))
            return 0
        numeric = []
        for c in cols:
            if c["type"] != "num":
                continue
            distinct = {v for v in c["values"] if v not in ("", None)}
            if len(distinct) >= 2:
                numeric.append(c)
        if not numeric:
            return 0
        # A column the click must reorder (not already ascending), if any.
        col = next((c for c in numeric if not is_ascending(c["values"])), numeric[0])
        key = col["key"]
        q = "%s, %s" % (json.dumps(name), json.dumps(key))
        if real_click:
            place = self.js("__pageCheck.place(%s)" % q)
            if not place["hit"]:
                self.problem("the %s table: its %r header is covered, a click there does not reach it" % (name, key))
                after = self.js("__pageCheck.click(%s)" % q)
            else:
                self.mouse_click(place["x"], place["y"])
                after = self.js("__pageCheck.column(%s)" % q)
        else:
            after = self.js("__pageCheck.click(%s)" % q)
        how = "a mouse click on" if real_click else "a click on"
        bad = numeric_order(after["values"])
        if bad:
            self.problem("the %s table: after %s the %r header it is not ascending: %s" % (name, how, key, bad))
        if after["sort"] != "ascending":
            self.problem("the %s table: after %s the %r header it says aria-sort=%r, not ascending"
                         % (name, how, key, after["sort"]))
        if after["arrow"] in ("none", "normal", '""', ""):
            self.problem("the %s table: the sorted %r header shows no arrow" % (name, key))
        again = self.js("__pageCheck.click(%s)" % q)
        bad = numeric_order(again["values"], descending=True)
        if bad:
            self.problem("the %s table: after a second click on the %r header it is not descending: %s"
                         % (name, key, bad))
        if again["sort"] != "descending":
            self.problem("the %s table: after a second click on the %r header it says aria-sort=%r, not descending"
                         % (name, key, again["sort"]))
        if again["values"] == after["values"]:
            self.problem("the %s table: a second click on the %r header did not change the order" % (name, key))
        return 1

    def run(self, url, doc, expect_figures):
        b, s = self.b, self.s
        for domain in ("Runtime", "Log", "Page", "Network"):
            b.call(domain + ".enable", None, s, self.deadline)
        nav = b.call("Page.navigate", {"url": url}, s, self.deadline)
        if nav.get("errorText"):
            self.problem("the page did not load: %s" % nav["errorText"])
            return
        b.wait_event("Page.loadEventFired", self.deadline)
        # The script draws synchronously; give it a few seconds more anyway
        # (a script that never ran leaves "loading").
        status = None
        settle = min(self.deadline - 1, time.monotonic() + 10)
        while time.monotonic() < settle:
            status = self.js("document.body ? document.body.getAttribute('data-status') : null")
            if status not in (None, "loading"):
                break
            time.sleep(0.05)
        if status in (None, "loading"):
            self.problem("the page's script never finished (body data-status is %r): did it run at all? "
                         "(an unescaped \"<!--\" or \"</\" in the embedded data swallows it)" % status)
        elif status != "ok":
            self.problem("the page did not render: its body data-status is %r, not 'ok'" % status)

        text = self.js("document.body ? document.body.innerText : ''") or ""
        flat = " ".join(text.split())
        for kind in ("law", "task"):
            for n in names(doc, kind):
                if " ".join(n.split()) not in flat:
                    self.problem("the %s %r is not on the page" % (kind, n))
        mode = doc.get("mode") if isinstance(doc, dict) else None
        want = {"loop": "through the full loop", "kinematic": "kinematic (projected features, ideal plant)"}.get(mode)
        if want and want not in flat:
            self.problem("the header does not say the mode (%r)" % want)

        self.js(HELPERS)
        sorted_tables = 0
        first = True
        for name in SORTED_TABLES:
            n = len(rows(doc, name))
            if n < 2:
                continue
            # The first table is clicked with the mouse, the others by the DOM.
            sorted_tables += self.sorts(name, n, real_click=first)
            first = False
        self.sorted_tables = sorted_tables
        summary = rows(doc, "summary")
        if len(summary) >= 2 and self.js("!!__pageCheck.table('summary')"):
            for key in ("task", "law"):
                if len({r.get(key) for r in summary}) >= 2:
                    q = "%s, %s" % (json.dumps("summary"), json.dumps(key))
                    self.js("__pageCheck.click(%s)" % q)
                    bad = self.js("__pageCheck.textOrder(%s)" % q)
                    if bad:
                        self.problem("the summary table: after a click on the %r header it is not in order: %s"
                                     % (key, bad))
                    break
            if len({r.get("law") for r in summary}) >= 2:
                f = self.js("__pageCheck.filterLaw('summary')")
                if f.get("missing"):
                    self.problem("the summary table has no law filter")
                else:
                    if not f["values"] or any(v != f["pick"] for v in f["values"]):
                        self.problem("the summary's law filter (%r) keeps other rows: %s" % (f["pick"], f["values"]))
                    if f["after"] != f["total"]:
                        self.problem("the summary's law filter, set back to all, shows %d of %d rows"
                                     % (f["after"], f["total"]))

        imgs = self.js("Array.prototype.map.call(document.images, function (i) {"
                       " return {src: i.getAttribute('src').slice(0, 60), ok: i.complete && i.naturalWidth > 0}; })")
        for i, im in enumerate(imgs):
            if not im["ok"]:
                self.problem("figure image %d (%s) did not load" % (i + 1, im["src"]))
        if len(imgs) < expect_figures:
            self.problem("the page shows %d figure images, the results have %d" % (len(imgs), expect_figures))

        b.drain(0.2)
        self.events_to_problems()

    def events_to_problems(self):
        urls = {ev["params"].get("requestId"): ev["params"].get("request", {}).get("url", "")
                for ev in self.b.events if ev.get("method") == "Network.requestWillBeSent"}
        for ev in self.b.events:
            m, p = ev.get("method"), ev.get("params", {})
            if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                args = " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))
                self.problem("console %s: %s" % (p.get("type"), args))
            elif m == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                desc = (d.get("exception") or {}).get("description") or d.get("text", "")
                self.problem("uncaught exception (line %s): %s" % (d.get("lineNumber", "?"), desc.splitlines()[0] if desc else ""))
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                e = p["entry"]
                self.problem("console error (%s): %s %s" % (e.get("source"), e.get("text"), e.get("url", "")))
            elif m == "Network.requestWillBeSent":
                u = p.get("request", {}).get("url", "")
                if urllib.parse.urlsplit(u).scheme not in ("file", "data", "about", "blob"):
                    self.problem("the page requests %s (it must be self-contained)" % u[:120])
            elif m == "Network.loadingFailed" and not p.get("canceled"):
                url = urls.get(p.get("requestId"), "")
                self.problem("a resource failed to load: %s %s" % (p.get("errorText"), url[:120]))
            elif m == "Page.javascriptDialogOpening":
                self.problem("the page opened a %s dialog: %s" % (p.get("type"), p.get("message")))
                self.b.send("Page.handleJavaScriptDialog", {"accept": False}, self.s)
            elif m in ("Inspector.targetCrashed", "Target.targetCrashed"):
                self.problem("the page crashed")


def main():
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    ap.add_argument("report", help="a report folder (with index.html) or an index.html")
    ap.add_argument("--chromium", help="the Chromium binary (default: $CHROMIUM, chromium, chromium-browser)")
    ap.add_argument("--timeout", type=float, default=60, help="seconds for the whole check (default 60)")
    ap.add_argument("-v", "--verbose", action="store_true", help="print Chromium's own log")
    a = ap.parse_args()

    t0 = time.monotonic()
    if os.path.isdir(a.report):
        page = os.path.join(a.report, "index.html")
    else:
        page = a.report
    page = os.path.abspath(page)
    if not os.path.isfile(page):
        print("%s: no page at %s" % (PROG, page), file=sys.stderr)
        return 2
    binary = find_chromium(a.chromium)
    if not binary:
        print("chromium not found: apt-get install chromium", file=sys.stderr)
        return 2

    problems = []
    with open(page, encoding="utf-8", errors="replace") as f:
        embedded, err = embedded_data(f.read())
    if err:
        problems.append(err)
    results_path = os.path.join(os.path.dirname(page), "results.json")
    doc = None
    if os.path.isfile(results_path):
        try:
            with open(results_path, encoding="utf-8") as f:
                doc = json.load(f)
        except ValueError as e:
            problems.append("results.json is not valid JSON (%s)" % e)
        if isinstance(doc, dict) and isinstance(embedded, dict) and without_figures(doc) != without_figures(embedded):
            problems.append("results.json and the data embedded in the page differ")
    if doc is None:
        doc = embedded if isinstance(embedded, dict) else {}
    # The page's own data holds the images (results.json may name them by
    # file instead).
    shown = embedded if isinstance(embedded, dict) else doc
    expect_figures = sum(1 for f in rows(shown, "figures") if isinstance(f.get("src"), str) and f["src"])

    url = urllib.parse.urljoin("file:", urllib.request.pathname2url(page))
    sorted_tables = 0
    browser = Browser(binary, a.verbose)
    try:
        deadline = time.monotonic() + a.timeout
        target = browser.call("Target.createTarget", {"url": "about:blank"}, deadline=deadline)["targetId"]
        session = browser.call("Target.attachToTarget", {"targetId": target, "flatten": True},
                               deadline=deadline)["sessionId"]
        check = Check(browser, session, deadline)
        try:
            check.run(url, doc, expect_figures)
        except TimeoutError:
            check.events_to_problems()
            check.problem("the check timed out after %g s" % a.timeout)
        except CdpError as e:
            check.events_to_problems()
            check.problem("the check could not finish: %s" % e)
        problems += check.problems
        sorted_tables = getattr(check, "sorted_tables", 0)
    except TimeoutError:
        print("%s: Chromium did not answer within %g s (its log: %s)" % (PROG, a.timeout, browser.stderr_tail()),
              file=sys.stderr)
        return 2
    except CdpError as e:
        print("%s: cannot drive Chromium: %s" % (PROG, e), file=sys.stderr)
        return 2
    finally:
        browser.close()

    took = time.monotonic() - t0
    seen = []
    for p in problems:
        if p not in seen:
            seen.append(p)
    if seen:
        for p in seen:
            print("%s: FAIL: %s" % (PROG, p))
        print("%s: %d problem(s) in %s (%.1f s)" % (PROG, len(seen), page, took))
        return 1
    print("%s: ok: %s (%d laws, %d tasks, %d tables sorted, %d figures; %.1f s)"
          % (PROG, page, len(names(doc, "law")), len(names(doc, "task")), sorted_tables, expect_figures, took))
    return 0


if __name__ == "__main__":
    sys.exit(main())
