#!/usr/bin/env bash
# The benchmark report page's test: the template
# (src/experiment/benchmark/page.html) filled as `servocell benchmark` fills
# it (the placeholder replaced by the results document, with every "<"
# written "\u003c"), checked in headless Chromium by
# scripts/check-benchmark-page.py, with no cargo build:
#
#   * the sample results (tests/data/benchmark-sample.json) pass, given as a
#     folder and as its index.html; so do a document with every list empty
#     and one with missing, ill-typed and unknown parts (the page must draw
#     them without an error);
#   * broken pages fail, so the check can fail: data that is not JSON (the
#     page's script throws), a script that throws, data holding "<!--" and
#     "<script" with only "</" escaped (it swallows the page's script), a
#     console error and a network request, results.json naming a law the
#     page does not show, and a template whose sort does nothing.
#
# About 20 s (10 checks of 1.5-2 s each; more while a build runs beside it).
#
# A report the crate wrote is checked the same way:
#   scripts/check-benchmark-page.py REPORT_DIR
# Needs python3 and Chromium (Debian: apt-get install chromium).
set -euo pipefail
cd "$(dirname "$0")/.."

template=src/experiment/benchmark/page.html
sample=tests/data/benchmark-sample.json
check=scripts/check-benchmark-page.py
work=$(mktemp -d "${TMPDIR:-/tmp}/servocell-page-test.XXXXXX")
trap 'rm -rf "$work"' EXIT
start=$SECONDS

# build_page TEMPLATE DATA_FILE RESULTS_FILE OUT_DIR: OUT_DIR/index.html from
# the template with DATA_FILE's text in place of the placeholder (not parsed:
# it may be broken on purpose), and a copy of RESULTS_FILE as results.json.
# ESCAPE=slash escapes "</" only (as "<\/"), which is not enough.
build_page() {
  python3 - "$@" <<'EOF'
import os, pathlib, shutil, sys
template, data, results, out = sys.argv[1:5]
placeholder = '{"servocell_benchmark_placeholder": true}'
text = pathlib.Path(template).read_text(encoding="utf-8")
if text.count(placeholder) != 1:
    sys.exit("test-benchmark-page.sh: %s has the placeholder %d times, not once" % (template, text.count(placeholder)))
# Every "<" as \u003c (it can only be inside JSON strings): then neither
# "</script" nor "<!--" (which, with a "<script" after it, would swallow the
# page's own script) can appear in the data block.
body = pathlib.Path(data).read_text(encoding="utf-8")
if os.environ.get("ESCAPE") == "slash":
    body = body.replace("</", "<\\/")
else:
    body = body.replace("<", "\\u003c")
out = pathlib.Path(out)
out.mkdir(parents=True, exist_ok=True)
(out / "index.html").write_text(text.replace(placeholder, body), encoding="utf-8")
shutil.copyfile(results, out / "results.json")
EOF
}

failed=0
# A check that cannot run (exit 2: no Chromium, say) stops the test with its
# message: it is neither a pass nor a meaningful failure.
cannot_check() { # RC OUTPUT
  if [ "$1" = 2 ]; then
    echo "test-benchmark-page.sh: cannot check:" >&2
    sed 's/^/    /' <<<"$2" >&2
    exit 2
  fi
}
expect_pass() { # NAME DIR_OR_PAGE
  local out rc=0
  out=$(python3 "$check" "$2" 2>&1) || rc=$?
  cannot_check "$rc" "$out"
  if [ "$rc" = 0 ]; then
    echo "test-benchmark-page.sh: ok: $1 passes"
  else
    echo "test-benchmark-page.sh: FAILED: $1 should pass, the check exited $rc:"
    sed 's/^/    /' <<<"$out"
    failed=1
  fi
}
expect_fail() { # NAME DIR
  local out rc=0
  out=$(python3 "$check" "$2" 2>&1) || rc=$?
  cannot_check "$rc" "$out"
  if [ "$rc" = 1 ]; then
    echo "test-benchmark-page.sh: ok: $1 fails, as it must:"
    sed 's/^/    /' <<<"$out"
  else
    echo "test-benchmark-page.sh: FAILED: $1 should fail (exit 1), the check exited $rc:"
    sed 's/^/    /' <<<"$out"
    failed=1
  fi
}

# The sample, as a folder and as a page path.
build_page "$template" "$sample" "$sample" "$work/sample"
expect_pass "the sample report" "$work/sample"
expect_pass "the sample report's index.html" "$work/sample/index.html"

# Every list empty.
python3 - "$sample" "$work/empty.json" <<'EOF'
import json, sys
doc = json.load(open(sys.argv[1]))
for k in ("tasks", "laws", "axes", "metrics", "summary", "leaderboard", "runs", "figures"):
    doc[k] = []
json.dump(doc, open(sys.argv[2], "w"), indent=1)
EOF
build_page "$template" "$work/empty.json" "$work/empty.json" "$work/empty"
expect_pass "a report with every list empty" "$work/empty"

# Parts missing, of the wrong type, unknown keys, nulls everywhere, markup in
# names (shown as text, and "</script>", "<!--" and "<script" escaped as the
# crate escapes them).
cat > "$work/odd.json" <<'EOF'
{"format": "servocell-benchmark", "version": 2, "mode": "kinematic", "seed": null,
 "laws": [{"name": "odd</script><b>law", "source": "rust"}, "not a law", null, {"name": "plain"}],
 "tasks": "not a list", "comment": "<!-- a <script> in a string",
 "axes": [{"name": "noise", "levels": "n/a"}],
 "metrics": [{"key": "success_rate"}, {"label": "no key"}, 7],
 "summary": [1, null, {"task": "t1", "law": "plain", "level": null, "success_rate": null, "failures": {}},
             {"task": "t1", "law": "odd</script><b>law", "success_rate": 50, "new_metric_px": 12345.678,
              "failures": {"timeout": 1}, "nested": {"a": [1, 2]}, "flag": true},
             {"task": "t1", "law": "plain", "success_rate": 0.00012, "new_metric_px": null, "failures": null}],
 "leaderboard": {"law": "plain"},
 "runs": [{"case": 0, "law": "plain", "task": "t1", "success": null, "mixed": 1},
          {"case": 1, "law": "plain", "task": "t1", "success": true, "mixed": "one"}],
 "figures": [{"title": "no image"}, {"src": null, "caption": "null src"}],
 "extra_top": {"unknown": true}, "notes": "free text"}
EOF
build_page "$template" "$work/odd.json" "$work/odd.json" "$work/odd"
expect_pass "a report with odd, missing and unknown parts" "$work/odd"

# Broken on purpose: each must fail.
printf '{"format": "servocell-benchmark", "laws": [' > "$work/not-json.txt"
build_page "$template" "$work/not-json.txt" "$sample" "$work/not-json"
expect_fail "a page whose data is not JSON (the script throws)" "$work/not-json"

build_page "$template" "$sample" "$sample" "$work/throws"
python3 - "$work/throws/index.html" <<'EOF'
import sys
p = sys.argv[1]
s = open(p, encoding="utf-8").read()
s = s.replace("</body>", "<script>throw new Error('deliberately broken page');</script>\n</body>")
open(p, "w", encoding="utf-8").write(s)
EOF
expect_fail "a page with a script that throws" "$work/throws"

ESCAPE=slash build_page "$template" "$work/odd.json" "$work/odd.json" "$work/slash"
expect_fail "a page whose data has \"<!--\" and \"<script\" with \"</\" escaped only" "$work/slash"

build_page "$template" "$sample" "$sample" "$work/noisy"
python3 - "$work/noisy/index.html" <<'EOF'
import sys
p = sys.argv[1]
s = open(p, encoding="utf-8").read()
s = s.replace("</body>", "<script>console.error('deliberate console error');"
              " fetch('http://127.0.0.1:9/').catch(function () {});</script>\n</body>")
open(p, "w", encoding="utf-8").write(s)
EOF
expect_fail "a page that logs an error and asks the network" "$work/noisy"

python3 - "$sample" "$work/ghost.json" <<'EOF'
import json, sys
doc = json.load(open(sys.argv[1]))
doc["laws"].append({"name": "ghost-law", "kind": "wrist", "source": "rust"})
json.dump(doc, open(sys.argv[2], "w"), indent=1)
EOF
build_page "$template" "$sample" "$work/ghost.json" "$work/ghost"
expect_fail "a page that does not show a law of results.json" "$work/ghost"

python3 - "$template" "$work/nosort.html" <<'EOF'
import sys
s = open(sys.argv[1], encoding="utf-8").read()
token = "dir * c"
if s.count(token) != 1:
    sys.exit("test-benchmark-page.sh: the template's sort comparison (%r) is not there once: update this test" % token)
open(sys.argv[2], "w", encoding="utf-8").write(s.replace(token, "0"))
EOF
build_page "$work/nosort.html" "$sample" "$sample" "$work/nosort"
expect_fail "a page whose sort does nothing" "$work/nosort"

if [ "$failed" != 0 ]; then
  echo "test-benchmark-page.sh: FAILED ($((SECONDS - start)) s)"
  exit 1
fi
echo "test-benchmark-page.sh: all good ($((SECONDS - start)) s)"
