#!/usr/bin/env python3
"""Render a draft doc whose numbers are tokens ⟦fig|series|metric|stat|decimals[|x]⟧:
computes each with `uavmec claims`, writes the doc with the numbers, and the
claims (text = the words around each number) into a claims JSON.
usage: render_claims.py DRAFT OUT_DOC DOC_NAME CLAIMS_JSON REPO [BIN]"""
import json, re, subprocess, sys, tempfile, os
draft, out_doc, doc_name, claims_out, repo = sys.argv[1:6]
bin_ = sys.argv[6] if len(sys.argv) > 6 else "target/release/uavmec"
text = open(draft).read()
tok = re.compile(r"⟦([^⟧]*)⟧")
specs = []
for m in tok.finditer(text):
    f = m.group(1).split("|")
    if len(f) not in (5, 6):
        sys.exit(f"bad token {m.group(0)}")
    fig, series, metric, stat, dec = f[:5]
    x = float(f[5]) if len(f) == 6 else None
    specs.append(dict(doc=doc_name, text="?", figure=fig, series=series, x=x,
                      metric=metric, statistic=stat, decimals=int(dec), value="?"))
with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as t:
    json.dump({"root": "results/full", "claims": specs}, t)
r = subprocess.run([bin_, "claims", "--file", t.name, "--repo", repo], capture_output=True, text=True)
os.unlink(t.name)
lines = [l for l in r.stdout.splitlines() if l.startswith(("ok", "FAIL"))]
assert len(lines) == len(specs), r.stdout + r.stderr
vals = []
for l, s in zip(lines, specs):
    m = re.search(r"written \?, computed (.*) \(" + re.escape(doc_name) + r"\)$", l)
    if not m or m.group(1).startswith("error"):
        sys.exit(f"cannot compute {s}: {l}")
    v = m.group(1)
    if False:
        v = v[1:]
    vals.append(v)
# substitute with markers, reflow prose, then find the numbers' positions
A, B = "\ue000", "\ue001"
it = iter(vals)
doc = tok.sub(lambda m: A + next(it) + B, text)
import textwrap
def reflow(doc, width=100):
    out, item, indent = [], [], ""
    fence = False
    def flush():
        nonlocal item
        if item and not any(A in l for l in item):
            out.extend(item)
            item = []
        if item:
            body = " ".join(l.strip() for l in item)
            if indent == "- " and body.startswith("- "):
                body = body[2:]
            first = indent
            sub = "  " if indent.startswith("- ") or indent == "- " else ""
            w = textwrap.fill(body, width=width, initial_indent=first, subsequent_indent=sub,
                              break_long_words=False, break_on_hyphens=False)
            out.append(w)
            item = []
    for line in doc.split("\n"):
        st = line.strip()
        if st.startswith("```"):
            flush(); fence = not fence; out.append(line); continue
        if fence or not st or st.startswith(("|", "#", "!")):
            flush(); out.append(line); continue
        if line.startswith("- "):
            flush(); indent = "- "; item = [line]; continue
        if item and (line.startswith("  ") or indent == ""):
            item.append(line); continue
        flush(); indent = ""; item = [line]
    flush()
    return "\n".join(out)
doc = reflow(doc)
spans, clean, i = [], [], 0
n = 0
for ch in doc:
    if ch == A:
        start = n
    elif ch == B:
        spans.append((start, n))
    else:
        clean.append(ch); n += 1
doc = "".join(clean)
assert len(spans) == len(vals)
claims = []
for (a, b), s, v in zip(spans, specs, vals):
    ls = doc.rfind("\n", 0, a) + 1
    le = doc.find("\n", b)
    le = len(doc) if le < 0 else le
    left = max(ls, a - 45)
    # start at a word boundary
    if left > ls:
        sp = doc.find(" ", left, a)
        left = sp + 1 if sp >= 0 else left
    right = min(le, b + 12)
    if right < le:
        sp = doc.rfind(" ", b, right)
        right = sp if sp > b else right
    s["text"] = doc[left:right]
    s["value"] = v
    if s["x"] is None:
        del s["x"]
    claims.append(s)
open(out_doc, "w").write(doc)
prev = {"root": "results/full", "claims": []}
if os.path.exists(claims_out):
    prev = json.load(open(claims_out))
    prev["claims"] = [c for c in prev["claims"] if c["doc"] != doc_name]
prev["claims"] += claims
json.dump(prev, open(claims_out, "w"), indent=1, ensure_ascii=False)
open(claims_out, "a").write("\n")
print(f"{len(claims)} claims from {draft}")
