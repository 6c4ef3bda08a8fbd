#!/usr/bin/env bash
# ctest Demo.*: runs `nudge demo` as a user does and checks what it leaves behind.
#   run_demo_test.sh CASE NUDGE CHECKER WORKDIR
# CASE run: a short demo (2 pushes) on the built-in objects; one summary line on stdout, a
#   progress line per stage on stderr, summary.json consistent with them, the stage outputs
#   (episode, model, PLY files other tools open), and report.html checked in headless Chromium by
#   scripts/check-report.py (every image loads, no console error, no network, every section).
# CASE bad: bad options and an unwritable output give one "error:" line and a non-zero exit.
set -uo pipefail

case_name=$1 nudge=$2 checker=$3 work=$4
python=${PYTHON3:-/usr/bin/python3}
fail() { echo "FAIL (demo $case_name): $*" >&2; exit 1; }
[[ -x $nudge ]] || fail "no nudge binary at $nudge"
mkdir -p "$work" || fail "cannot create $work"

if [[ $case_name == bad ]]; then
  for args in "--pushes 0" "--count 99" "--depth lidar" "--out /proc/nudge-demo"; do
    # shellcheck disable=SC2086
    err=$("$nudge" demo $args 2>&1 >/dev/null)
    rc=$?
    [[ $rc -ne 0 ]] || fail "nudge demo $args exited 0"
    [[ $(printf '%s\n' "$err" | wc -l) -eq 1 && $err == error:* ]] ||
      fail "nudge demo $args: expected one 'error:' line, got: $err"
    echo "nudge demo $args -> exit $rc: $err"
  done
  exit 0
fi

out="$work/demo"
rm -rf "$out"
"$nudge" demo --seed 1 --pushes 2 --out "$out" >"$work/demo.stdout" 2>"$work/demo.stderr"
rc=$?
cat "$work/demo.stderr"
[[ $rc -eq 0 ]] || fail "nudge demo exited $rc"
[[ $(wc -l <"$work/demo.stdout") -eq 1 ]] || fail "stdout is not one line: $(cat "$work/demo.stdout")"
grep -q '^demo seed 1: ' "$work/demo.stdout" || fail "unexpected summary: $(cat "$work/demo.stdout")"

OUT=$out STDERR="$work/demo.stderr" "$python" - <<'EOF' || fail "outputs"
import json, os, re, sys
out = os.environ["OUT"]
err = open(os.environ["STDERR"]).read()
def check(cond, what):
    if not cond:
        print("FAIL:", what, file=sys.stderr)
        sys.exit(1)
s = json.load(open(os.path.join(out, "summary.json")))
for key in ("seed", "lifted", "message", "stages", "wall_seconds", "evaluation"):
    check(key in s, "summary.json lacks " + key)
order = ["segment", "learn", "complete", "mesh", "plan", "grasp"]
objects = sorted({st["object"] for st in s["stages"]})
check(objects == list(range(1, len(objects) + 1)) and objects, "objects %s" % objects)
check(s["objects_tried"] == len(objects), "objects_tried")
for k in objects:
    stages = [st for st in s["stages"] if st["object"] == k]
    names = [st["stage"] for st in stages]
    check(names == order[:len(names)], "object %d: stages out of order: %s" % (k, names))
    for st in stages[:-1]:
        check(st["ok"], "object %d: stage %s failed but the attempt went on" % (k, st["stage"]))
    if k < objects[-1]:
        check(not (names == order and stages[-1]["ok"]), "object %d was lifted, yet another was tried" % k)
    for st in stages:
        check(st["seconds"] >= 0, "negative time")
        tag = st["stage"] + ("" if k == 1 else r" \(object %d\)" % k)
        check(re.search(r"\] %s: .*\(\d+\.\d s\)" % tag, err), "no progress line for " + tag)
last = [st for st in s["stages"] if st["object"] == objects[-1]]
names = [st["stage"] for st in last]
# 2 pushes per object, and up to 3 more given back for an object abandoned as too wide.
pushes = re.findall(r"\] segment: push (\d) of 2", err)
check(1 <= len(pushes) <= 5 * len(objects), "push progress lines: %s" % pushes)
e = s["evaluation"]
check(0.0 <= e["f1"] <= 1.0 and 1 <= len(e["pushes"]) <= 5, "evaluation figures")
check(e["attempts"] == len(objects), "evaluation attempts")
check(s["lifted"] == (names == order and last[-1]["ok"]), "lifted disagrees with the stages")
check(os.path.isfile(os.path.join(out, "segmentation", "segmentation.json")), "no episode")
for k in (1, 2):
    for f in ("push.json", "change.png", "overlay.png", "confirmed.ply"):
        check(os.path.isfile(os.path.join(out, "segmentation", "push-%d" % k, f)), "push-%d/%s" % (k, f))
if "learn" in names:
    check(os.path.isfile(os.path.join(out, "model", "model.json")), "no model")
if "mesh" in names:
    for f in ("completed.ply", "mesh.ply"):
        head = open(os.path.join(out, f), "rb").read(200)
        check(head.startswith(b"ply\n") and b"element vertex" in head, f + " is no PLY")
        n = int(re.search(rb"element vertex (\d+)", head).group(1))
        check(n > 100, f + " has %d vertices" % n)
    check(open(os.path.join(out, "mesh.obj")).read(2) in ("v ", "# "), "mesh.obj")
g = json.load(open(os.path.join(out, "grasp.json")))
check("plan" in g and "execution" in g, "grasp.json")
print("outputs ok: stages", names, "lifted", s["lifted"], "F1 %.3f" % e["f1"])
EOF

"$python" "$checker" "$out/report.html" --screenshot "$out/screenshot.png" \
  --require-text "Stages" --require-text "Scene and initial hypotheses" \
  --require-text "Pushes: change detection" --require-text "Quality against the ground truth" \
  --require-text "the robot never saw any of this" || fail "report.html"
[[ -s $out/screenshot.png ]] || fail "no screenshot"
