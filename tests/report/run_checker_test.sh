#!/usr/bin/env bash
# Tests scripts/check-report.py on the fixtures next to this script (ctest ReportChecker.*).
#   run_checker_test.sh CASE CHECKER FIXTURES WORKDIR
# CASE: good | bad | bad-page | missing-browser. A missing Chromium or ChromeDriver FAILS the
# test (CI installs them with scripts/install-deps.sh); nothing here is ever skipped.
set -uo pipefail

case_name=$1 checker=$2 fixtures=$3 work=$4
python=${PYTHON3:-/usr/bin/python3}
fail() { echo "FAIL ($case_name): $*" >&2; exit 1; }

[[ -x $python ]] || fail "no Python 3 at $python (set PYTHON3)"
[[ -f $checker ]] || fail "no checker at $checker"

# Every process of a run names its temporary folder, which lives under this test's own TMPDIR,
# so leftovers of this test (and only this test) can be found afterwards.
# Short, under /tmp: Chromium puts its singleton socket in TMPDIR, and a socket path longer than
# 108 bytes (a build folder deep in a clone) makes the browser exit at start.
tmp=$(mktemp -d /tmp/ckr-XXXXXX) || fail "cannot create a temporary folder"
trap 'rm -rf "$tmp" "$tmp.err"' EXIT
shot="$work/$case_name.png"
rm -f "$shot"

run() {  # run ARGS...: the checker's exit code in $rc, stdout in $out, stderr in $err
  local started=$SECONDS
  out=$(TMPDIR=$tmp timeout -k 5 90 "$python" "$checker" "$@" 2>"$tmp.err")
  rc=$?
  err=$(cat "$tmp.err")
  echo "--- check-report.py $* (exit $rc, $((SECONDS - started)) s)"
  [[ -n $out ]] && printf '%s\n' "$out"
  [[ -n $err ]] && printf 'stderr: %s\n' "$err"
  ((SECONDS - started < 60)) || fail "the checker took $((SECONDS - started)) s (limit 60 s)"
  # /proc rather than ps (no procps needed); a zombie's cmdline is empty, a live process's is not.
  local left
  left=$(LEFT_TMP=$tmp "$python" -c 'import os
for pid in filter(str.isdigit, os.listdir("/proc")):
    try: cmd = open("/proc/%s/cmdline" % pid, "rb").read()
    except OSError: continue
    if pid != str(os.getpid()) and os.environ["LEFT_TMP"].encode() in cmd:
        print(pid, cmd.replace(b"\0", b" ").decode(errors="replace")[:150])')
  [[ -z $left ]] || fail "processes left behind:"$'\n'"$left"
  [[ -z $(ls -A "$tmp") ]] || fail "temporary files left in $tmp: $(ls -A "$tmp")"
}

browser_missing() {
  [[ $rc -eq 2 && ($err == *"missing chromium"* || $err == *"missing chromedriver"*) ]] &&
    fail "Chromium/ChromeDriver missing; install the Debian packages chromium chromium-driver" \
      "(scripts/install-deps.sh): $err"
  [[ $rc -eq 2 ]] && fail "the checker could not run: $err"
}

expect_line() {  # expect_line REGEX: some output line matches
  grep -Eq -- "$1" <<<"$out" || fail "no output line matches: $1"
}

png_height() {
  "$python" -c 'import struct,sys
d=open(sys.argv[1],"rb").read(24)
assert d[:8]==b"\x89PNG\r\n\x1a\n", "not a PNG"
print(struct.unpack(">II", d[16:24])[1])' "$1"
}

case $case_name in
good)
  run "$fixtures/good.html" --screenshot "$shot" --expect-images 3 \
    --require-text "Nudge demo report" --require-text "End of report."
  browser_missing
  [[ $rc -eq 0 ]] || fail "good.html must pass (exit $rc)"
  [[ $(wc -l <<<"$out") -eq 1 ]] || fail "expected one summary line"
  expect_line "^report ok: 3 images, 1 svg, 0 console errors, screenshot $shot\$"
  h=$(png_height "$shot") || fail "no PNG screenshot at $shot"
  ((h > 2000)) || fail "screenshot is $h px high: not the full page (> 2000 px)"
  ;;
bad | bad-page)
  extra=()
  [[ $case_name == bad-page ]] && extra=(--console page)
  run "$fixtures/bad.html" --screenshot "$shot" --expect-images 5 \
    --require-text "Broken report" --require-text "notDefinedAnywhere" "${extra[@]}"
  browser_missing
  [[ $rc -eq 1 ]] || fail "bad.html must fail with exit 1 (exit $rc)"
  expect_line '^image 0 broken \(naturalWidth 0\): src="missing-overlay\.png" alt="missing overlay"$'
  expect_line '^image 1 broken \(naturalWidth 0\): src="data:image/png;base64,AAAAAAAAAAAA" alt="corrupt data"$'
  expect_line '^svg 0 has zero size \(0x0\): empty chart$'
  expect_line '^expected 5 images, found 2$'
  expect_line "^required text not found: 'notDefinedAnywhere'\$"  # script text is no page text
  expect_line '^network request to non-file URL: http://127\.0\.0\.1:9/remote\.css$'
  if [[ $case_name == bad ]]; then  # the browser's own log
    expect_line '^console error console-api: .*bad\.html [0-9]+:[0-9]+ "deliberate console error from bad\.html"$'
    expect_line '^console error javascript: .*bad\.html [0-9]+:[0-9]+ Uncaught ReferenceError: notDefinedAnywhere is not defined$'
    expect_line '^console error network: .*missing-overlay\.png - Failed to load resource: net::ERR_FILE_NOT_FOUND$'
    n=10
  else  # the collector injected before the page's scripts
    expect_line '^console error page: deliberate console error from bad\.html$'
    expect_line '^console error page: Uncaught ReferenceError: notDefinedAnywhere is not defined$'
    expect_line '^console error page: failed to load img .*missing-overlay\.png$'
    n=11
  fi
  grep -q "Broken report" <<<"$out" && fail "required text that is there was reported"
  [[ $(wc -l <<<"$out") -eq $n ]] || fail "expected $n problem lines, got $(wc -l <<<"$out")"
  png_height "$shot" >/dev/null || fail "no PNG screenshot at $shot (it is taken on failure too)"
  ;;
missing-browser)
  run "$fixtures/good.html" --screenshot "$shot" --chromium "$work/no-such-chromium"
  [[ $rc -eq 2 ]] || fail "a missing browser must exit 2 (exit $rc)"
  [[ $err == *"missing chromium"*"install the Debian packages chromium and chromium-driver"* ]] ||
    fail "no clear message for a missing browser"
  [[ -z $out ]] || fail "nothing belongs on stdout"
  ;;
*) fail "unknown case" ;;
esac
rm -rf "$tmp" "$tmp.err"
echo "PASS ($case_name)"
