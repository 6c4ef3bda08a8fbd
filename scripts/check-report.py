#!/usr/bin/python3
"""Checks a self-contained HTML report (e.g. `nudge demo`'s OUT/report.html) in headless Chromium.

Usage:
  check-report.py REPORT.html --screenshot OUT.png [--expect-images N] [--require-text STRING ...]

Starts its own ChromeDriver on a free port (headless Chromium, --no-sandbox, --disable-gpu, a
temporary profile, --allow-file-access-from-files, window 1280x2000), speaks the W3C WebDriver HTTP
protocol to it with the Python standard library only, opens file:///abs/path/REPORT.html, waits
for the page and its images to load and checks:
  (a) every <img> is complete with naturalWidth > 0, every outermost inline <svg> has a non-zero
      size;
  (b) the browser log (goog:loggingPrefs browser=ALL, read from POST /session/{id}/se/log, the
      endpoint ChromeDriver supports in W3C mode) holds no SEVERE entry: console.error, uncaught
      script errors and failed resource loads;
  (c) the page fetched nothing but file:, data: (and in-page blob:) URLs: the resource timing
      entries and the DevTools network events of the performance log;
  (d) --expect-images N: exactly N <img> elements; --require-text S (repeatable): S occurs in
      the page's text;
and saves a full-page PNG screenshot (also when a check fails).

Exit 0 with one summary line ("report ok: 23 images, 2 svg, 0 console errors, screenshot X.png"),
1 with one line per problem, 2 when the check could not run (missing browser, bad arguments,
timeout). Chromium and ChromeDriver are always stopped; the whole run is bounded (--timeout,
default 35 s, plus at most ~13 s to stop the browser).
"""

import argparse
import base64
import glob
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request

PROG = "check-report"
LOCAL_SCHEMES = ("file:", "data:", "blob:")
# Internal pages Chromium may show before the report is opened; never the report's own requests.
INTERNAL_SCHEMES = ("chrome:", "chrome-untrusted:", "devtools:", "about:", "chrome-extension:")


class SetupError(Exception):
    """The check could not run (exit 2)."""


class Deadline(Exception):
    """The overall time limit was reached."""


STAGE = ["starting chromedriver"]  # what the run was doing, for the timeout message


def stage(what):
    STAGE[0] = what


def find_binary(explicit, env_name, candidates):
    if explicit:
        return explicit if os.path.isfile(explicit) and os.access(explicit, os.X_OK) else None
    env = os.environ.get(env_name)
    if env:
        return env if os.path.isfile(env) and os.access(env, os.X_OK) else None
    for c in candidates:
        path = c if os.path.isabs(c) else shutil.which(c)
        if path and os.path.isfile(path) and os.access(path, os.X_OK):
            return path
    return None


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Driver:
    """A ChromeDriver process and one W3C session, with every call bounded by a deadline."""

    def __init__(self, chromedriver, chromium, deadline, workdir):
        self.deadline = deadline
        self.workdir = workdir
        self.port = free_port()
        self.base = "http://127.0.0.1:%d" % self.port
        self.session = None
        self.browser_pid = None
        self.log_path = os.path.join(workdir, "chromedriver.log")
        self.profile = os.path.join(workdir, "profile")
        os.mkdir(self.profile)
        self.chromium = chromium
        # The browser's default profile folder, where its crash handler keeps its database, moves
        # into this run's folder too: nothing is written to $HOME, and every process of the run
        # names the folder on its command line (see profile_pids).
        # Its TMPDIR (singleton socket, scoped_dir folders that a browser killed while closing
        # leaves behind) is a folder of this run, removed with it; outside the run's folder only
        # when that path is so long that the socket path would pass 108 bytes.
        self.tmp = os.path.join(workdir, "tmp")
        if len(self.tmp) > 48:
            self.tmp = tempfile.mkdtemp(prefix="ckr", dir="/tmp")
        else:
            os.mkdir(self.tmp)
        env = dict(os.environ, XDG_CONFIG_HOME=os.path.join(workdir, "config"),
                   XDG_CACHE_HOME=os.path.join(workdir, "cache"), TMPDIR=self.tmp)
        # Own process group: the driver and the browser it starts are stopped together.
        self.proc = subprocess.Popen(
            [chromedriver, "--port=%d" % self.port, "--log-path=" + self.log_path],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env=env, start_new_session=True)

    def remaining(self, cap=None):
        left = self.deadline - time.monotonic()
        if left <= 0:
            raise Deadline()
        return left if cap is None else min(left, cap)

    def call(self, method, path, body=None, cap=20.0):
        data = json.dumps(body).encode() if body is not None else None
        req = urllib.request.Request(self.base + path, data=data, method=method,
                                     headers={"Content-Type": "application/json; charset=utf-8"})
        try:
            with urllib.request.urlopen(req, timeout=self.remaining(cap)) as resp:
                payload = resp.read()
                status = resp.status
        except urllib.error.HTTPError as e:
            payload = e.read()
            status = e.code
        except (socket.timeout, TimeoutError):
            raise Deadline()
        except (urllib.error.URLError, ConnectionError) as e:
            raise SetupError("chromedriver stopped answering (%s); log: %s"
                             % (getattr(e, "reason", e), self.log_path))
        try:
            value = json.loads(payload or b"{}").get("value")
        except ValueError:
            value = None
        return status, value

    def sess(self, method, path, body=None, cap=20.0):
        return self.call(method, "/session/%s%s" % (self.session, path), body, cap)

    def start(self):
        while True:
            if self.proc.poll() is not None:
                raise SetupError("chromedriver exited at start (code %s); log: %s"
                                 % (self.proc.returncode, self.log_path))
            try:
                status, value = self.call("GET", "/status", cap=1.0)
                if status == 200 and value and value.get("ready"):
                    break
            except (SetupError, urllib.error.URLError, ConnectionError, OSError):
                pass  # not listening yet
            if time.monotonic() > self.deadline - 1:
                raise Deadline()
            time.sleep(0.1)
        args = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--user-data-dir=" + self.profile, "--allow-file-access-from-files",
                "--window-size=1280,2000", "--no-first-run", "--no-default-browser-check",
                "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--disable-extensions", "--hide-scrollbars",
                "--force-device-scale-factor=1"]
        caps = {"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "pageLoadStrategy": "normal",
            "goog:loggingPrefs": {"browser": "ALL", "performance": "ALL"},
            "goog:chromeOptions": {"binary": self.chromium, "args": args},
        }}}
        stage("starting Chromium")
        # A browser that exits while starting (seen on a loaded machine: "Chrome instance
        # exited") is started again, twice at most.
        # The singleton files of one that died (self.tmp/org.chromium.Chromium.*) are removed
        # before the next starts.
        tmp_pattern = os.path.join(self.tmp, "org.chromium.Chromium.*")
        for attempt in range(3):
            before = set(glob.glob(tmp_pattern))
            status, value = self.call("POST", "/session", caps, cap=30.0)
            if status == 200 and value and "sessionId" in value:
                break
            for pid in self.profile_pids():
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:
                    pass
            for left in set(glob.glob(tmp_pattern)) - before:
                shutil.rmtree(left, ignore_errors=True)
            msg = (value or {}).get("message", "") if isinstance(value, dict) else str(value)
            if "exited" not in str(msg) or attempt == 2:
                break
            time.sleep(1.0)
        if status != 200 or not value or "sessionId" not in value:
            msg = (value or {}).get("message", "no answer") if isinstance(value, dict) else value
            first = str(msg).splitlines()[0] if msg else "unknown error"
            raise SetupError("could not start Chromium through chromedriver: %s (log: %s)"
                             % (first, self.log_path))
        self.session = value["sessionId"]
        self.browser_pid = value.get("capabilities", {}).get("goog:processID")

    def stop(self):
        """Ends the session, the driver and every process that uses this run's profile."""
        if self.session:
            try:
                self.call("DELETE", "/session/%s" % self.session, cap=3.0)
            except Exception:
                pass
            self.session = None
            # Let the browser the driver closed exit (and the driver reap it) before the driver
            # itself is stopped; its crash handler stays until it is killed below.
            end = time.monotonic() + 2
            while time.monotonic() < end and self.browser_pid in self.profile_pids():
                time.sleep(0.05)
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
            except OSError:
                pass
            try:
                self.proc.wait(timeout=2)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except OSError:
                    pass
                self.proc.wait(timeout=2)
        # Browser and crashpad processes outside the driver's group: found by this run's
        # unique profile folder (or the browser pid chromedriver reported), never by name.
        for sig in (signal.SIGTERM, signal.SIGKILL):
            pids = self.profile_pids()
            if not pids:
                break
            for pid in pids:
                try:
                    os.kill(pid, sig)
                except OSError:
                    pass
            end = time.monotonic() + 2
            while time.monotonic() < end and self.profile_pids():
                time.sleep(0.05)
        if not self.tmp.startswith(self.workdir + os.sep):
            shutil.rmtree(self.tmp, ignore_errors=True)

    def profile_pids(self):
        pids = []
        me = os.getpid()
        for entry in os.listdir("/proc"):
            if not entry.isdigit() or int(entry) == me:
                continue
            try:
                with open("/proc/%s/cmdline" % entry, "rb") as f:
                    cmd = f.read()
                with open("/proc/%s/stat" % entry, "rb") as f:
                    state = f.read().rsplit(b")", 1)[-1].split()[0]
            except OSError:
                continue
            if state == b"Z":
                continue
            if self.workdir.encode() in cmd or (self.browser_pid and int(entry) == self.browser_pid
                                                and b"chrom" in cmd):
                pids.append(int(entry))
        return pids


def run_js(drv, script, args=None, cap=10.0):
    status, value = drv.sess("POST", "/execute/sync", {"script": script, "args": args or []}, cap)
    if status != 200:
        msg = value.get("message", "") if isinstance(value, dict) else value
        raise SetupError("script failed in the page: %s" % str(msg).splitlines()[0])
    return value


def cdp(drv, cmd, params, cap=20.0):
    """A DevTools command through ChromeDriver's goog/cdp/execute, or None if unsupported."""
    status, value = drv.sess("POST", "/goog/cdp/execute", {"cmd": cmd, "params": params}, cap)
    return value if status == 200 else None


def read_log(drv, kind):
    status, value = drv.sess("POST", "/se/log", {"type": kind})
    return value if status == 200 and isinstance(value, list) else None


# Installed before any page script runs when the browser log cannot be read.
COLLECTOR = r"""
(function () {
  if (window.__checkReportErrors) return;
  var errs = window.__checkReportErrors = [];
  window.addEventListener('error', function (e) {
    if (e.target && e.target !== window && e.target.tagName)
      errs.push('failed to load ' + e.target.tagName.toLowerCase() + ' ' +
                String(e.target.src || e.target.href || '').slice(0, 80));
    else {
      var m = String(e.message || e.error);
      errs.push(/^Uncaught/.test(m) ? m : 'Uncaught ' + m);
    }
  }, true);
  window.addEventListener('unhandledrejection', function (e) {
    errs.push('Unhandled rejection ' + e.reason);
  });
  var orig = console.error;
  console.error = function () {
    errs.push(Array.prototype.map.call(arguments, String).join(' '));
    return orig.apply(console, arguments);
  };
})();
"""

# Waits (by the caller's polling) until the document and its images have settled; lazily loaded
# images are scrolled into view so they load.
SETTLE_JS = r"""
if (document.readyState !== 'complete') return false;
var pending = Array.prototype.filter.call(document.images, function (i) { return !i.complete; });
pending.forEach(function (i) { if (i.loading === 'lazy') i.scrollIntoView(); });
return pending.length === 0;
"""

INSPECT_JS = r"""
function label(el, src) {
  var s = src || '';
  var short = s.length > 48 ? s.slice(0, 48) + '...' : s;
  var alt = el.getAttribute('alt');
  return 'src="' + short + '"' + (alt ? ' alt="' + alt.slice(0, 60) + '"' : '');
}
var imgs = Array.prototype.map.call(document.images, function (i, k) {
  return {index: k, ok: i.complete && i.naturalWidth > 0, complete: i.complete,
          natural: i.naturalWidth, label: label(i, i.getAttribute('src'))};
});
var svgs = Array.prototype.filter.call(document.querySelectorAll('svg'), function (s) {
  return !(s.parentElement && s.parentElement.closest('svg'));
}).map(function (s, k) {
  var r = s.getBoundingClientRect();
  var name = s.getAttribute('aria-label') || s.id ||
             ((s.querySelector('title') || {}).textContent || '');
  return {index: k, w: r.width, h: r.height, label: String(name).slice(0, 60)};
});
var names = performance.getEntriesByType('navigation').concat(
    performance.getEntriesByType('resource')).map(function (e) { return e.name; });
var text = document.body ? document.body.innerText : '';
// All text but that of scripts and styles, hidden (e.g. a closed <details>) or not.
var parts = [document.title];
if (document.body) {
  var walk = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT, {acceptNode: function (n) {
    return n.parentElement && n.parentElement.closest('script,style,noscript,template')
        ? NodeFilter.FILTER_REJECT : NodeFilter.FILTER_ACCEPT;
  }});
  for (var n = walk.nextNode(); n; n = walk.nextNode()) parts.push(n.nodeValue);
}
var textContent = parts.join(' ');
var w = Math.max(document.documentElement.scrollWidth, document.body ? document.body.scrollWidth : 0);
var h = Math.max(document.documentElement.scrollHeight, document.body ? document.body.scrollHeight : 0);
return {imgs: imgs, svgs: svgs, resources: names, text: text, textContent: textContent,
        width: w, height: h, collected: window.__checkReportErrors || null,
        url: location.href, readyState: document.readyState};
"""


def short_url(url):
    return url if len(url) <= 80 else url[:77] + "..."


def network_requests_from_perf(entries, report_url):
    """URLs the page requested, from the DevTools events after the report's navigation began."""
    urls = []
    started = False
    for entry in entries:
        try:
            msg = json.loads(entry["message"])["message"]
        except (KeyError, ValueError, TypeError):
            continue
        method = msg.get("method", "")
        params = msg.get("params", {})
        if method == "Network.requestWillBeSent":
            url = params.get("request", {}).get("url", "")
            if not started:
                started = url == report_url or params.get("documentURL") == report_url
            if started:
                urls.append(url)
        elif method == "Network.webSocketCreated" and started:
            urls.append(params.get("url", ""))
        elif method == "Page.frameStartedNavigating" and params.get("url") == report_url:
            started = True
    return urls


def take_screenshot(drv, path, width, height):
    """Full-page PNG: DevTools capture beyond the viewport, else the viewport after a resize."""
    width = max(1, min(int(width or 1280), 16384))
    height = max(1, min(int(height or 2000), 16384))
    run_js(drv, "window.scrollTo(0, 0); return true;")
    shot = cdp(drv, "Page.captureScreenshot", {
        "format": "png", "captureBeyondViewport": True, "fromSurface": True,
        "clip": {"x": 0, "y": 0, "width": width, "height": height, "scale": 1}}, cap=30.0)
    data = shot.get("data") if isinstance(shot, dict) else None
    if not data:
        drv.sess("POST", "/window/rect", {"width": max(width, 1280), "height": height})
        status, data = drv.sess("GET", "/screenshot", cap=30.0)
        if status != 200 or not isinstance(data, str):
            raise SetupError("screenshot failed")
    png = base64.b64decode(data)
    if not png.startswith(b"\x89PNG\r\n\x1a\n"):
        raise SetupError("screenshot is not a PNG")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "wb") as f:
        f.write(png)


def check(drv, report_path, opts):
    problems = []
    report_url = "file://" + urllib.parse.quote(report_path)
    drv.sess("POST", "/timeouts", {"pageLoad": int(drv.remaining(30) * 1000), "script": 10000})

    # Console errors: the real browser log when ChromeDriver serves it (W3C-mode path
    # /se/log; the legacy /log is refused in W3C mode, /goog/log does not exist), otherwise a
    # collector injected before any page script runs, otherwise one the report brought along.
    status, types = drv.sess("GET", "/se/log/types")
    use_log = status == 200 and isinstance(types, list) and "browser" in types
    use_log = use_log and opts.console == "auto"
    use_perf = status == 200 and isinstance(types, list) and "performance" in types
    injected = False
    if use_log:
        read_log(drv, "browser")  # drops whatever the start page logged
    if use_perf:
        read_log(drv, "performance")
    if not use_log:
        injected = cdp(drv, "Page.addScriptToEvaluateOnNewDocument", {"source": COLLECTOR}) \
            is not None

    stage("opening the report")
    status, value = drv.sess("POST", "/url", {"url": report_url}, cap=drv.remaining(30))
    if status != 200:
        msg = value.get("message", "") if isinstance(value, dict) else value
        raise SetupError("could not open %s: %s" % (report_url, str(msg).splitlines()[0]))

    stage("waiting for the page and its images")
    settle_end = time.monotonic() + min(opts.settle, max(0.0, drv.remaining() - 10))
    settled = False
    while True:
        settled = bool(run_js(drv, SETTLE_JS))
        if settled or time.monotonic() > settle_end:
            break
        time.sleep(0.1)
    time.sleep(0.2)  # late console output, e.g. a setTimeout(0) error
    stage("inspecting the page")
    info = run_js(drv, INSPECT_JS, cap=20.0)

    # (a) images and inline svg
    for img in info["imgs"]:
        if not img["ok"]:
            why = "not loaded" if not img["complete"] else "broken (naturalWidth 0)"
            problems.append("image %d %s: %s" % (img["index"], why, img["label"]))
    for svg in info["svgs"]:
        if not (svg["w"] > 0 and svg["h"] > 0):
            problems.append("svg %d has zero size (%gx%g)%s" % (
                svg["index"], svg["w"], svg["h"], (": " + svg["label"]) if svg["label"] else ""))
    if opts.expect_images is not None and len(info["imgs"]) != opts.expect_images:
        problems.append("expected %d images, found %d" % (opts.expect_images, len(info["imgs"])))

    # (b) console errors
    errors = []
    if use_log:
        for e in read_log(drv, "browser") or []:
            if e.get("level") == "SEVERE":
                errors.append("%s: %s" % (e.get("source", "console"),
                                          " ".join(str(e.get("message", "")).split())))
    elif injected or info.get("collected") is not None:
        errors = ["page: " + " ".join(str(m).split()) for m in (info.get("collected") or [])]
    else:
        problems.append("console errors not checked: no browser log, no DevTools, "
                        "no window.__checkReportErrors collector")
    for e in errors:
        problems.append("console error %s" % (e if len(e) <= 200 else e[:197] + "..."))

    # (c) requests to anything but local files and inline data
    requested = list(info["resources"])
    if use_perf:
        requested += network_requests_from_perf(read_log(drv, "performance") or [], report_url)
    seen = set()
    for url in requested:
        if url.startswith(LOCAL_SCHEMES) or url.startswith(INTERNAL_SCHEMES) or url in seen:
            continue
        seen.add(url)
        problems.append("network request to non-file URL: %s" % short_url(url))

    # (d) text
    def squeeze(t):
        return " ".join(str(t or "").split())
    page_texts = (squeeze(info["text"]), squeeze(info["textContent"]))
    for text in opts.require_text or []:
        if not any(squeeze(text) in t for t in page_texts):
            problems.append("required text not found: %r" % text)

    if not settled:
        problems.append("page did not finish loading within %g s" % opts.settle)

    stage("taking the screenshot")
    take_screenshot(drv, opts.screenshot, info["width"], info["height"])
    return problems, info, len(errors)


def main(argv):
    ap = argparse.ArgumentParser(
        prog="check-report.py",
        description="Check a self-contained HTML report in headless Chromium via ChromeDriver.")
    ap.add_argument("report", help="the report's HTML file")
    ap.add_argument("--screenshot", required=True, metavar="OUT.png",
                    help="where to write the full-page PNG screenshot")
    ap.add_argument("--expect-images", type=int, metavar="N",
                    help="the report must hold exactly N <img> elements")
    ap.add_argument("--require-text", action="append", metavar="STRING",
                    help="text the page must contain (repeatable)")
    ap.add_argument("--timeout", type=float, default=35.0,
                    help="limit for the checks in seconds (default 35; stopping the browser "
                    "afterwards takes at most ~13 s more, usually 0.3 s)")
    ap.add_argument("--settle", type=float, default=15.0,
                    help="how long to wait for the page and its images (default 15 s)")
    ap.add_argument("--console", choices=("auto", "page"), default="auto",
                    help="where console errors come from: auto = the browser log if ChromeDriver "
                    "serves it, else a collector injected before the page's scripts; page = "
                    "always the injected collector (to test that fallback)")
    ap.add_argument("--chromium", help="browser binary (default $CHROMIUM, "
                    "/usr/lib/chromium/chromium, chromium, chromium-browser, google-chrome)")
    ap.add_argument("--chromedriver", help="driver binary (default $CHROMEDRIVER, chromedriver)")
    opts = ap.parse_args(argv)

    report = os.path.abspath(opts.report)
    if not os.path.isfile(report):
        print("%s: no such report: %s" % (PROG, opts.report), file=sys.stderr)
        return 2
    chromium = find_binary(opts.chromium, "CHROMIUM", [
        "/usr/lib/chromium/chromium", "chromium", "chromium-browser", "google-chrome"])
    chromedriver = find_binary(opts.chromedriver, "CHROMEDRIVER", [
        "chromedriver", "/usr/lib/chromium/chromedriver", "/usr/bin/chromedriver"])
    missing = []
    if not chromium:
        missing.append("chromium (%s)" % (opts.chromium or os.environ.get("CHROMIUM")
                                          or "not on PATH, not /usr/lib/chromium/chromium"))
    if not chromedriver:
        missing.append("chromedriver (%s)" % (opts.chromedriver or os.environ.get("CHROMEDRIVER")
                                              or "not on PATH"))
    if missing:
        print("%s: cannot run: missing %s; install the Debian packages chromium and "
              "chromium-driver (scripts/install-deps.sh)" % (PROG, " and ".join(missing)),
              file=sys.stderr)
        return 2

    deadline = time.monotonic() + opts.timeout
    workdir = tempfile.mkdtemp(prefix="check-report-")
    drv = None

    def on_signal(signum, _frame):
        raise KeyboardInterrupt("signal %d" % signum)

    def on_alarm(_signum, _frame):
        raise Deadline()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGHUP)}
    signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, opts.timeout + 2)  # backstop for any blocking call
    code = 2
    try:
        drv = Driver(chromedriver, chromium, deadline, workdir)
        drv.start()
        problems, info, nerrors = check(drv, report, opts)
        if problems:
            for p in problems:
                print(p)
            code = 1
        else:
            print("report ok: %d images, %d svg, %d console errors, screenshot %s"
                  % (len(info["imgs"]), len(info["svgs"]), nerrors, opts.screenshot))
            code = 0
    except Deadline:
        print("%s: timed out after %g s while %s" % (PROG, opts.timeout, STAGE[0]),
              file=sys.stderr)
    except SetupError as e:
        print("%s: %s" % (PROG, e), file=sys.stderr)
    except KeyboardInterrupt as e:
        print("%s: interrupted (%s)" % (PROG, e), file=sys.stderr)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        try:
            if drv is not None:
                drv.deadline = time.monotonic() + 10  # room for the cleanup calls
                drv.stop()
        finally:
            for s, h in old.items():
                signal.signal(s, h)
            if code != 2 or not os.environ.get("CHECK_REPORT_KEEP"):
                shutil.rmtree(workdir, ignore_errors=True)
            else:
                print("%s: chromedriver log kept in %s" % (PROG, workdir), file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
