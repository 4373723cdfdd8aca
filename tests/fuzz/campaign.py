#!/usr/bin/env python3
"""A long mutation campaign over every subcommand (issue #25, session 13).

Not part of the suite: run by hand with fresh seeds, at low priority, for
as long as there is time (`nice -n 19 python3 tests/fuzz/campaign.py
--bin target/release/axcal --seed 7 --runs 5000 --jobs 2`). It runs the
release binary itself (a process a run) on mutations tests/fuzz.rs does
not make: CSV structure (duplicated, missing, renamed and reordered header
names, a BOM, CR or CRLF endings, blank and whitespace lines, unicode,
very long lines, thousands of columns or rows), numbers at the edges of
f64 and of integer types, TOML and JSON structure (wrong types, nested
tables, duplicate keys and tables, arrays one short or one long, deep
nesting) and option values at and past every limit. The contract checked
is the fuzz test's (since session 14 as strictly): exit 0 with finite
outputs, or exit 2 with one line (warnings aside): after a mutated file,
`FILE:LINE: problem` naming that file, or a whole-file refusal or an
option's refusal docs/formats.md's table "refusals without a line" lists
(`refusal_problem`); after mutated options, the option's refusal naming
what was typed, or an input's refusal; never another exit, a run
past its time (60 s of CPU, --limit) or memory (4 GB of address space),
an input changed, a temporary file left. Each failure is kept in a folder
under --keep with its command line, to rerun by hand.

Since session 16 (camp8) it also puts at an input's path what no text
mutation makes (an empty file, NUL, invalid UTF-8, UTF-16, a file cut at a
byte, a folder, nothing, links to /dev/null, to nowhere, to themselves and
to a good copy, a sparse 3 GiB file, standard input), at the output's path
a folder, a FIFO, a link, a read-only file, an input under another name
(`..`, a linked folder, a hard link) or a missing folder (refused, nothing
there touched), adds two to four options at once and scales typed numbers
far out, and runs 4 % of the cases again with standard error or output at
/dev/full (docs/guide.md: the same exit; 0, 1 or 2). Running as root, an
unreadable file cannot be made (root reads it): not tried.

A study is timed strictly (session 16; until then any timeout after its
"this study may fit up to ..." warning passed, which hid a hang in any
study the work budget admits): one that warns gets, while it runs, twice
its own estimate and 30 s of CPU (the estimate is its most work at
limits::STUDY_SECONDS_PER_POSE, read from src/limits.rs), and past that
it fails. One whose allowance is beyond --long-cap (300 s), or that runs
past --limit without a warning (a study under limits::STUDY_WARN_WORK may
take ten CPU-minutes unannounced), is run again at one trial a grid point
(`--trials 1`, every grid point and estimator still fitted) under the same
rule, and a timeout there fails. Only a study beyond --long-cap even at one
trial is left unchecked: counted, kept and listed in the summary.
In short: a timeout is a failure unless the study's own warned figure
(its "may fit up to W poses", times STUDY_SECONDS_PER_POSE) puts it beyond
the time the campaign gives (--limit, raised to twice that estimate and
30 s up to --long-cap) even at one trial; the warning alone excuses
nothing.
"""
import argparse
import concurrent.futures as cf
import json
import os
import random
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIX = ROOT / "fixtures"


def fx(p):
    return (FIX / p).read_bytes()


# ---------------------------------------------------------------- mutations

EDGE_NUMBERS = [
    "1e308", "-1e308", "1.7976931348623157e308", "2.2250738585072014e-308", "4.9e-324", "-4.9e-324",
    "1e-310", "-0", "-0.0", "+0", "0e0", "1e+308", "9223372036854775807", "-9223372036854775808",
    "9223372036854775808", "18446744073709551615", "4294967295", "4294967296", "2147483648", "-2147483649",
    "1e19", "1e20", "1e6", "1e7", "1e9", "1e12", "1e15", "1e-9", "1e-15", "0.000000000000000000000000001",
    "123456789012345678901234567890", "1.", ".5", "5.", "1e5.5", "0x1p3", "1_000", "١٢٣", "１２", "1e", "e5",
    " 5", "5 ", "\t5", "+-5", "--5", "5e-324", "nan", "inf", "-inf", "NaN", "Infinity", "1.0e+00000000000000000001",
]

UNICODE = ["é", "ß", "\u200b", "\u202e", "\ufeff", "日本", "🙂", "\u0301", "Ａ", "\u2028", "\x7f", "\x1b[31m"]

INT_EDGES = ["0", "1", "2", "-1", "-0", "3", "4294967295", "4294967296", "9223372036854775807", "18446744073709551616",
             "1e3", "1e6", "1e9", "1e12", "2.5", "0.5", "1.0", "1e308"]


def lines(t):
    return t.split("\n")


def csv_mut(rng, data):
    """One CSV mutation tests/fuzz.rs lacks; (bytes, description)."""
    t = data.decode("utf-8", "replace")
    L = t.split("\n")
    hdr = next((i for i, l in enumerate(L) if l and not l.startswith("#") and not l.startswith("//")), 0)
    sep = ";" if L[hdr].count(";") > L[hdr].count(",") else ","
    names = L[hdr].split(sep)
    rows = [i for i in range(hdr + 1, len(L)) if L[i].strip() and not L[i].startswith("#")]
    k = rng.randrange(24)
    w = len(names)
    a, b = rng.randrange(w), rng.randrange(w)
    if k == 0:
        names2 = list(names)
        names2[a] = names[b]
        L[hdr] = sep.join(names2)
        return "\n".join(L).encode(), f"header name {a+1} := '{names[b]}' (duplicate)"
    if k == 1:
        names2 = list(names)
        names2[a], names2[b] = names2[b], names2[a]
        L[hdr] = sep.join(names2)
        return "\n".join(L).encode(), f"header names {a+1} and {b+1} swapped (data kept)"
    if k == 2:
        del L[hdr]
        return "\n".join(L).encode(), "header line removed"
    if k == 3:
        names2 = [n for i, n in enumerate(names) if i != a]
        L[hdr] = sep.join(names2)
        return "\n".join(L).encode(), f"header name {a+1} removed (data kept)"
    if k == 4:
        return b"\xef\xbb\xbf" + data, "UTF-8 BOM"
    if k == 5:
        return t.replace("\n", "\r").encode(), "CR line endings"
    if k == 6:
        return t.replace("\n", "\r\n").encode(), "CRLF"
    if k == 7:
        i = rng.randrange(hdr + 1, len(L) + 1)
        L.insert(i, rng.choice(["", " ", "\t", sep * (w - 1), "   " + sep, "#", "\r"]))
        return "\n".join(L).encode(), f"blank/whitespace line at {i+1}"
    if k == 8 and rows:
        r = rng.choice(rows)
        f = L[r].split(sep)
        u = rng.choice(UNICODE)
        j = rng.randrange(len(f))
        f[j] = f[j] + u if rng.random() < 0.5 else u + f[j]
        L[r] = sep.join(f)
        return "\n".join(L).encode(), f"unicode {u!r} in field {j+1} of line {r+1}"
    if k == 9:
        names2 = list(names)
        u = rng.choice(UNICODE)
        names2[a] = names2[a] + u
        L[hdr] = sep.join(names2)
        return "\n".join(L).encode(), f"unicode {u!r} after header name {a+1}"
    if k == 10 and rows:
        r = rng.choice(rows)
        n = rng.choice([10_000, 1_000_000, 3_000_000])
        L[r] = L[r] + sep + "1" * n
        return "\n".join(L).encode(), f"line {r+1} + a {n}-char field"
    if k == 11:
        n = rng.choice([100, 5000, 40000])
        L[hdr] = L[hdr] + "".join(f"{sep}c{i}" for i in range(n))
        for r in rows:
            L[r] = L[r] + (sep + "0") * n
        return "\n".join(L).encode(), f"{n} more columns"
    if k == 12 and rows:
        col = rng.randrange(w)
        v = rng.choice(EDGE_NUMBERS)
        for r in rows:
            f = L[r].split(sep)
            if col < len(f):
                f[col] = v
            L[r] = sep.join(f)
        return "\n".join(L).encode(), f"column {col+1} := {v!r} on every row"
    if k == 13 and rows:
        r = rng.choice(rows)
        f = L[r].split(sep)
        j = rng.randrange(len(f))
        v = rng.choice(EDGE_NUMBERS)
        f[j] = v
        L[r] = sep.join(f)
        return "\n".join(L).encode(), f"field {j+1} of line {r+1} := {v!r}"
    if k == 14 and rows:
        times = rng.choice([20, 200, 2000])
        body = [L[r] for r in rows]
        return ("\n".join(L[: hdr + 1] + body * times) + "\n").encode(), f"data rows repeated {times}x"
    if k == 15 and rows:
        return "\n".join(l + sep if i >= hdr else l for i, l in enumerate(L) if l).encode(), "trailing separator on every line"
    if k == 16 and rows:
        r = rng.choice(rows)
        f = L[r].split(sep)
        j = rng.randrange(len(f))
        f[j] = '"' + f[j] + '"'
        L[r] = sep.join(f)
        return "\n".join(L).encode(), f"field {j+1} of line {r+1} quoted"
    if k == 17:
        names2 = list(names)
        names2[a] = rng.choice([" " + names2[a], names2[a] + " ", names2[a].upper(), "", '"' + names2[a] + '"'])
        L[hdr] = sep.join(names2)
        return "\n".join(L).encode(), f"header name {a+1} := {names2[a]!r}"
    if k == 18 and rows:
        # every row's field at a column swapped for a different row's (ids shuffled)
        col = rng.randrange(w)
        vals = [L[r].split(sep)[col] if col < len(L[r].split(sep)) else "" for r in rows]
        rng.shuffle(vals)
        for r, v in zip(rows, vals):
            f = L[r].split(sep)
            if col < len(f):
                f[col] = v
            L[r] = sep.join(f)
        return "\n".join(L).encode(), f"column {col+1} shuffled"
    if k == 19 and rows:
        keep = rng.choice([1, 2, 3, 5])
        return ("\n".join(L[: hdr + 1] + [L[r] for r in rows[:keep]]) + "\n").encode(), f"only {keep} data rows"
    if k == 20:
        return (t.rstrip("\n")).encode(), "no final newline"
    if k == 21:
        return data.replace(b"\n", b"\n\n"), "blank line after every line"
    if k == 22 and rows:
        r = rng.choice(rows)
        f = L[r].split(sep)
        del f[rng.randrange(len(f))]
        L[r] = sep.join(f)
        return "\n".join(L).encode(), f"line {r+1} one field short"
    if k == 23 and rows:
        # the numbers of one row scaled to the edges of f64
        r = rng.choice(rows)
        s = rng.choice(["e300", "e-300", "e30", "e-30"])
        L[r] = re.sub(r"(?<![\w.])(-?\d+\.\d+)(?![\w.])", lambda m: m.group(1) + s, L[r])
        return "\n".join(L).encode(), f"line {r+1}'s decimals *{s}"
    return num_mut(rng, data)


def num_mut(rng, data):
    t = data.decode("utf-8", "replace")
    spans = [m.span() for m in re.finditer(r"(?<![\w.\"])-?\d+(\.\d+)?([eE][-+]?\d+)?(?![\w.])", t)]
    if not spans:
        return data, "no-op"
    s, e = rng.choice(spans)
    v = rng.choice(EDGE_NUMBERS + INT_EDGES)
    return (t[:s] + v + t[e:]).encode(), f"number {t[s:e]!r} at {s} := {v!r}"


TOML_VALS = ["[]", "[1]", "[1, 2]", "[1, 2, 3, 4, 5, 6, 7]", "[[1, 2], [3, 4]]", "{}", "{ a = 1 }", "\"\"", "\"é\"",
             "true", "1979-05-27T07:32:00Z", "-1", "0", "9223372036854775807", "-9223372036854775808", "1e308",
             "-1e308", "5e-324", "-0.0", "nan", "inf", "-inf", "2.5", "1e6", "1e9", "[\"a\", 1]", "[nan]", "[inf, 0, 0]",
             "[1e308, 1e308, 1e308]", "[0, 0, 0]", "[-0.0, 0, 0]", "\"\"\"multi\nline\"\"\""]


def toml_mut(rng, data):
    t = data.decode("utf-8", "replace")
    L = t.split("\n")
    keys = [i for i, l in enumerate(L) if "=" in l and not l.lstrip().startswith("#")]
    tables = [i for i, l in enumerate(L) if l.strip().startswith("[")]
    k = rng.randrange(16)
    if k <= 3 and keys:
        i = rng.choice(keys)
        key = L[i].split("=")[0]
        v = rng.choice(TOML_VALS)
        L[i] = f"{key}= {v}"
        return "\n".join(L).encode(), f"line {i+1} {key.strip()} := {v}"
    if k == 4 and keys:
        i = rng.choice(keys)
        key, val = L[i].split("=", 1)
        val = val.split("#")[0].strip()
        if val.startswith("["):
            items = [x for x in val.strip("[]").split(",") if x.strip()]
            op = rng.randrange(3)
            if op == 0 and items:
                items = items[:-1]
            elif op == 1:
                items = items + [items[-1] if items else "1"]
            else:
                items = items * 3
            L[i] = f"{key}= [{', '.join(x.strip() for x in items)}]"
            return "\n".join(L).encode(), f"array at line {i+1} length {len(items)}"
        L[i] = f"{key}= [{val}]"
        return "\n".join(L).encode(), f"line {i+1} value wrapped in an array"
    if k == 5 and tables:
        i = rng.choice(tables)
        h = L[i].strip()
        nh = rng.choice([h.replace("[[", "[").replace("]]", "]"), "[" + h + "]" if not h.startswith("[[") else h,
                         h.rstrip("]") + ".x" + "]" * (2 if h.startswith("[[") else 1), h.upper()])
        L[i] = nh
        return "\n".join(L).encode(), f"table line {i+1} := {nh}"
    if k == 6 and tables:
        i = rng.choice(tables)
        j = next((x for x in tables if x > i), len(L))
        block = L[i:j]
        return "\n".join(L[:j] + block + L[j:]).encode(), f"table at line {i+1} duplicated"
    if k == 7 and tables:
        i = rng.choice(tables)
        j = next((x for x in tables if x > i), len(L))
        return "\n".join(L[:i] + L[j:]).encode(), f"table at line {i+1} removed"
    if k == 8 and keys:
        i = rng.choice(keys)
        return "\n".join(L[:i] + L[i + 1:]).encode(), f"key line {i+1} removed"
    if k == 9:
        depth = rng.choice([64, 1000, 100000])
        s = "x = " + "[" * depth + "]" * depth + "\n"
        return (s + t).encode() if rng.random() < 0.5 else (t + "\n" + s).encode(), f"array nested {depth} deep"
    if k == 10:
        extra = rng.choice([
            "\n[unknown]\nx = 1\n", "\nunknown_key = 1\n", "\n[[nominal]]\n", "\n[[nominal]]\ntheta = 0\n",
            "\n[grid]\n", "\n[tracker]\nsigma_range = -1\n", "\n[[target]]\nname = \"S1\"\nposition = [0, 0, 0]\n",
            "\n[[target]]\nname = \"\"\nposition = [1e308, 0, 0]\nnormal = [0, 0, 0]\n",
            "\n[[tool]]\nname = \"g\"\nxyz = [0, 0]\nrpy_deg = [0, 0, 0]\n", "\n[report]\ncustomer = 5\n",
            "\n[report]\ndate = \"x\"\n", "\n[[limits]]\njoint = 0\nmin = 0\nmax = 0\n",
            "\n[[limits]]\njoint = 1\nmin = -1e308\nmax = 1e308\n", "\n[[limits]]\njoint = 1\nmin = 5\nmax = 5\n",
        ])
        return (t + extra).encode(), f"append {extra!r}"
    if k == 11:
        return b"\xef\xbb\xbf" + data, "UTF-8 BOM"
    if k == 12:
        return t.replace("\n", "\r\n").encode(), "CRLF"
    if k == 13 and keys:
        i = rng.choice(keys)
        key, val = L[i].split("=", 1)
        L[i] = f"{key.strip()} = {val.strip()}\n{key.strip()} = {val.strip()}"
        return "\n".join(L).encode(), f"key at line {i+1} twice"
    if k == 14 and keys:
        i = rng.choice(keys)
        key, val = L[i].split("=", 1)
        nk = rng.choice([key.strip() + "é", '"' + key.strip() + '"', key.strip().upper(), key.strip() + "_"])
        L[i] = f"{nk} = {val.strip()}"
        return "\n".join(L).encode(), f"key at line {i+1} := {nk}"
    return num_mut(rng, data)


def json_mut(rng, data):
    try:
        v = json.loads(data)
    except Exception:
        return num_mut(rng, data)
    paths = []

    def walk(x, p):
        paths.append(p)
        if isinstance(x, dict):
            for kk, vv in x.items():
                walk(vv, p + [kk])
        elif isinstance(x, list):
            for i, vv in enumerate(x[:8]):
                walk(vv, p + [i])
            if len(x) > 8:
                i = random.Random(len(paths)).randrange(len(x))
                walk(x[i], p + [i])

    walk(v, [])
    p = rng.choice(paths[1:] or paths)

    def get(x, p):
        for s in p:
            x = x[s]
        return x

    parent = get(v, p[:-1]) if p else None
    last = p[-1] if p else None
    cur = get(v, p)
    k = rng.randrange(12)
    desc = "/".join(map(str, p))
    if k == 0 and parent is not None:
        if isinstance(parent, dict):
            del parent[last]
        else:
            del parent[last]
        return json.dumps(v, indent=2).encode(), f"remove {desc}"
    if k == 1:
        new = rng.choice([None, "x", "", True, [], {}, [1], 0, -1, 1e308, -1e308, 5e-324, -0.0, 2 ** 64, 2 ** 63, 1.5,
                          "NaN", [None], {"a": 1}])
        if parent is None:
            v = new
        else:
            parent[last] = new
        return json.dumps(v, indent=2).encode(), f"{desc} := {new!r}"
    if k == 2 and isinstance(cur, list):
        op = rng.randrange(4)
        if op == 0 and cur:
            cur.pop()
        elif op == 1:
            cur.append(cur[-1] if cur else 0)
        elif op == 2:
            cur.clear()
        else:
            cur.extend(cur * 3)
        return json.dumps(v, indent=2).encode(), f"array {desc} resized to {len(cur)}"
    if k == 3 and isinstance(cur, (int, float)) and not isinstance(cur, bool):
        new = rng.choice([0, -cur, cur * 1e300, cur * 1e-300, 2 ** 64, -0.0, 5e-324, 1e308, cur + 1, -1, 1e9])
        parent[last] = new
        return json.dumps(v, indent=2).encode(), f"{desc} := {new!r}"
    if k == 4 and isinstance(cur, str):
        new = rng.choice(["", cur + "é", cur * 1000, "x" * 100000, "\u0000", cur.upper(), "P0", "S9", "1", "nominal",
                          "R", "P", "mm", "m", "chain", "circle"])
        parent[last] = new
        return json.dumps(v, indent=2).encode(), f"{desc} := {new[:20]!r}"
    if k == 5:
        depth = rng.choice([100, 200, 5000])
        s = data.decode("utf-8", "replace")
        i = s.rfind("}")
        return (s[:i] + ', "deep": ' + "[" * depth + "]" * depth + s[i:]).encode(), f"array nested {depth}"
    if k == 6 and isinstance(parent, dict):
        s = json.dumps(v, indent=2)
        key = json.dumps(last)
        i = s.find(key + ":")
        if i >= 0:
            return (s[:i] + key + ": " + json.dumps(rng.choice([0, "x", None, []])) + ",\n" + s[i:]).encode(), f"{desc} key twice"
    if k == 7:
        return b"\xef\xbb\xbf" + data, "UTF-8 BOM"
    if k == 8 and isinstance(cur, dict):
        cur[rng.choice(["extra", "zzz", ""])] = rng.choice([1, None, {}, []])
        return json.dumps(v, indent=2).encode(), f"extra key in {desc}"
    if k == 9 and isinstance(cur, list) and cur:
        rng.shuffle(cur)
        return json.dumps(v, indent=2).encode(), f"array {desc} shuffled"
    if k == 10 and isinstance(cur, list) and len(cur) >= 2 and isinstance(parent, (dict, list)):
        # element of a row-list swapped with another row's
        i, j = rng.randrange(len(cur)), rng.randrange(len(cur))
        cur[i] = cur[j]
        return json.dumps(v, indent=2).encode(), f"{desc}[{i}] := [{j}]"
    return num_mut(rng, data)


def text_mut(rng, data):
    k = rng.randrange(3)
    if k == 0:
        return csv_mut(rng, data)
    return num_mut(rng, data)


def opt_mut(rng, words, sub_opts):
    """Options: a value at or past a limit; an option of the subcommand added."""
    w = list(words)
    k = rng.randrange(6)
    vals = INT_EDGES + EDGE_NUMBERS[:30] + ["auto", "none", "", "all", "1/0", "0/1", "2/2", "-1/2", "1/18446744073709551616",
                                          "1:scale", "7:scale", "0:scale", "1:scale=nan", "2:curve=1e308", "joint 1",
                                          "axis 9", "target S9", "dir_urad=0,pos_mm=0", "dir_urad=nan", "1,1,1", "0.0.0",
                                          # session 16: tiny and huge values, overflow to inf, odd forms
                                          "1e-300", "-1e-300", "1e300", "1e309", "-1e309", "1e-7", "99999999999999999999",
                                          "00001", "1/1", "3/2", "0/0", "0x10", "1,", ",1", "1e3,1e3,1e3", "-0/2"]
    if k == 4 and sub_opts:
        # odd combinations: two to four of the subcommand's options at once
        add = []
        for o in rng.sample(sub_opts, min(len(sub_opts), rng.randrange(2, 5))):
            add += [o, rng.choice(vals)]
        return w + add, f"added {' '.join(add)!r}"
    if k == 5:
        # a typed number scaled far out (1e-12 ... 1e12 times)
        ni = [i for i, x in enumerate(w) if re.fullmatch(r"-?\d+(\.\d+)?", x)]
        if ni:
            i = rng.choice(ni)
            s = rng.choice([1e-12, 1e-6, 1e-3, 1e3, 1e6, 1e12, -1.0])
            old = w[i]
            w[i] = repr(float(old) * s) if "." in old or s < 1 else str(int(float(old) * s))
            return w, f"value {old!r} := {w[i]!r}"
    if k <= 1 and sub_opts:
        o = rng.choice(sub_opts)
        v = rng.choice(vals)
        if rng.random() < 0.5:
            return w + [f"{o}={v}"], f"added {o}={v!r}"
        return w + [o, v], f"added {o} {v!r}"
    vi = [i for i, x in enumerate(w) if not x.startswith("--")]
    if k == 2 and vi:
        i = rng.choice(vi)
        v = rng.choice(vals)
        old = w[i]
        w[i] = v
        if i > 0 and w[i - 1].startswith("--") and rng.random() < 0.5:
            w[i - 1 : i + 1] = [f"{w[i - 1]}={v}"]
        return w, f"value {old!r} := {v!r}"
    if k == 3 and sub_opts:
        o = rng.choice(sub_opts)
        v1, v2 = rng.choice(vals), rng.choice(vals)
        return w + [o, v1, o, v2], f"added {o} twice ({v1!r}, {v2!r})"
    return w, "no-op"


MUT = {"csv": csv_mut, "toml": toml_mut, "json": json_mut, "text": text_mut}


class Placed:
    """An input put in place otherwise than as a file of its bytes (session
    16, camp8): a folder, nothing, a link (to /dev/null, to nowhere, to
    itself, to a good copy elsewhere), a sparse file past the size limit, or
    standard input ('-' typed for the path, the bytes piped in)."""

    def __init__(self, how, data):
        self.how, self.data = how, data

    def __len__(self):
        return len(self.data)


PLACES = ["dir", "missing", "devnull", "dangling", "loop", "symlink", "sparse", "stdin"]


def fs_mut(rng, data):
    """A mutation of what the path holds rather than of its text: bytes no
    text mutation makes (empty, NUL, invalid UTF-8, UTF-16, cut at a byte)
    or a [`Placed`] input."""
    k = rng.randrange(13)
    if k == 0:
        return b"", "empty file"
    if k == 1 and data:
        i = rng.randrange(len(data))
        return data[:i] + b"\0" + data[i:], f"NUL byte at {i}"
    if k == 2 and data:
        i = rng.randrange(len(data))
        b = rng.choice([b"\xff", b"\xc3", b"\xe9", b"\xed\xa0\x80", b"\xf4\x90\x80\x80"])
        return data[:i] + b + data[i:], f"invalid UTF-8 {b!r} at {i}"
    if k == 3:
        return data.decode("utf-8", "replace").encode("utf-16"), "UTF-16 (with its BOM)"
    if k == 4 and data:
        i = rng.randrange(len(data))
        return data[:i], f"cut at byte {i}"
    how = PLACES[(k - 5) % len(PLACES)]
    return Placed(how, data), f"placed: {how}"


def place(p, m, d):
    """Puts the [`Placed`] input `m` at `p` (in the run's folder `d`)."""
    if m.how == "dir":
        p.mkdir()
        (p / "x.csv").write_bytes(m.data)
    elif m.how == "devnull":
        p.symlink_to("/dev/null")
    elif m.how == "dangling":
        p.symlink_to(d / "nowhere" / p.name)
    elif m.how == "loop":
        p.symlink_to(p)
    elif m.how == "symlink":
        (d / "real").mkdir(exist_ok=True)
        (d / "real" / p.name).write_bytes(m.data)
        p.symlink_to(d / "real" / p.name)
    elif m.how == "sparse":
        with open(p, "wb") as f:
            f.truncate(3 << 30)  # 3 GiB of nothing on disk: past every input's size limit


def placed_intact(p, m, d):
    """The [`Placed`] input as it was put (None), or what changed."""
    if m.how == "dir":
        return None if p.is_dir() and (p / "x.csv").read_bytes() == m.data else "the folder changed"
    if m.how in ("missing", "stdin"):
        return None if not os.path.lexists(p) else "a file was made at the path"
    if m.how == "sparse":
        return None if p.is_file() and p.stat().st_size == 3 << 30 and not p.is_symlink() else "the sparse file changed"
    if not p.is_symlink():
        return "the link was replaced"
    if m.how == "symlink" and (d / "real" / p.name).read_bytes() != m.data:
        return "the link's file changed"
    return None


# Where an output may be put instead of a fresh path (session 16, camp8):
# each must be refused, none may be written through, except where said.
OUT_FILE = ["dir", "fifo", "symlink", "dangling", "noparent", "readonly", "input", "input-dotdot", "input-linkdir", "hardlink", "slash"]
OUT_DIR = ["file", "fifo", "noparent", "inputs-dir", "symlink-dir"]
# exit 0 is right for these: a folder of the inputs (the outputs' names are
# not the inputs'), and a link to an empty folder
OUT_MAY_WRITE = {"inputs-dir", "symlink-dir", "hardlink"}


# ---------------------------------------------------------------- scenarios

def run(bin_, args, cwd=None, timeout=120):
    return subprocess.run([bin_] + args, capture_output=True, cwd=cwd, timeout=timeout)


def must(bin_, args):
    o = run(bin_, [str(a) for a in args])
    if o.returncode != 0:
        sys.exit(f"setup failed: {args}: {o.stderr.decode()}")
    return o


def setup(bin_, d):
    """Inputs made by the binary: results, verification, ISO files, partials."""
    d = Path(d)
    d.mkdir(parents=True, exist_ok=True)
    P = lambda n: str(d / n)
    (d / "ex-robot.toml").write_bytes(fx("example/robot.toml"))
    (d / "exr-robot.toml").write_bytes(fx("example-readings/robot.toml"))
    must(bin_, ["identify", "--robot", FIX / "example/robot.toml", "--measurements", FIX / "example/measurements.csv", "--out", P("ex-chain.json"), "--quiet"])
    must(bin_, ["identify", "--robot", FIX / "example-readings/robot.toml", "--measurements", FIX / "example-readings/measurements.csv", "--out", P("exr-chain.json"), "--quiet"])
    must(bin_, ["identify", "--robot", FIX / "example-readings/robot.toml", "--measurements", FIX / "example-readings/measurements.csv", "--out", P("exr-terms.json"), "--quiet", "--terms", "2:scale,3:curve"])
    must(bin_, ["verify", "--robot", FIX / "example-readings/robot.toml", "--result", P("exr-chain.json"), "--measurements", FIX / "example-readings/validation.csv", "--out", P("verify.json")])
    must(bin_, ["iso9283", "plan", "--robot", FIX / "plan/robot.toml", "--cycles", "8", "--out", P("iso-test.csv")])
    must(bin_, ["simulate", "--robot", FIX / "plan/robot.toml", "--iso", P("iso-test.csv"), "--repeatability", "0.01", "--out-dir", P("isosim")])
    must(bin_, ["iso9283", "evaluate", "--robot", P("isosim/robot.toml"), "--measurements", P("isosim/iso.csv"), "--commanded", P("iso-test.csv"), "--out", P("iso.json"), "--drift-cycles", "3"])
    must(bin_, ["plan", "--robot", FIX / "plan/robot.toml", "--out", P("plan.csv"), "--mode", "sweeps", "--budget", "18", "--iterations", "1", "--candidates", "1", "--validation-poses", "4"])
    (d / "cfg.toml").write_text("seed = 5\ntrials = 6\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nsigma = [0.01]\nposes = [4]\n")
    for sh in ["0/2", "1/2"]:
        must(bin_, ["study", "--config", P("cfg.toml"), "--out", P("shards"), "--shard", sh, "--threads", "1"])
    must(bin_, ["study", "plan", "--config", P("cfg.toml"), "--shards", "2", "--out", P("specs")])
    must(bin_, ["simulate", "--robot", FIX / "example-readings/robot.toml", "--readings", "--poses", "5", "--targets", "1", "--noise", "0.01", "--validation", "3", "--seed", "2", "--drift-mm", "0.01", "--drift-poses", "3", "--out-dir", P("driftsim")])
    R = lambda n: (d / n).read_bytes()
    plan_robot = fx("plan/robot.toml")
    txt = plan_robot.decode()
    targets = "\n\n".join("[[target]]" + t.split("\n\n")[0] for t in txt.split("[[target]]")[1:]) + "\n"
    tool_robot = fx("example/robot.toml") + b"\n[[tool]]\nname = \"g\"\nxyz = [10.0, -20.0, 150.0]\nrpy_deg = [5.0, 80.0, -30.0]\n"
    I = lambda name, kind, b: (name, kind, b)
    rr, rm, rv = fx("example-readings/robot.toml"), fx("example-readings/measurements.csv"), fx("example-readings/validation.csv")
    er, em, ev = fx("example/robot.toml"), fx("example/measurements.csv"), fx("example/validation.csv")
    idr = ["identify", "--robot", "{robot}", "--measurements", "{meas}", "--out", "{out}", "--quiet"]
    S = []

    def sc(label, argv, inputs, out, opts=None):
        S.append(dict(label=label, argv=argv, inputs=inputs, out=out, opts=opts))

    for m in ["chain", "circle", "closed-form"]:
        sc(f"identify {m}", idr + ["--method", m], [I("robot", "toml", er), I("meas", "csv", em)], "result.json")
        sc(f"identify {m} (readings)", idr + ["--method", m], [I("robot", "toml", rr), I("meas", "csv", rm)], "result.json")
    sc("identify options", idr + ["{@opts}"], [I("robot", "toml", rr), I("meas", "csv", rm)], "result.json",
       ["--terms", "2:scale,3:curve", "--cv-folds", "3"])
    sc("identify fix", idr + ["{@opts}"], [I("robot", "toml", rr), I("meas", "csv", rm)], "result.json",
       ["--fix", "axis 2", "--fix-from", "nominal"])
    sc("identify drift", idr + ["{@opts}"], [I("robot", "toml", rr), I("meas", "csv", R("driftsim/measurements.csv"))], "result.json",
       ["--drift", "2"])
    sc("identify variance", idr + ["{@opts}"], [I("robot", "toml", rr), I("meas", "csv", rm)], "result.json",
       ["--variance-components", "auto"])
    sc("identify joint-angles", idr + ["{@opts}"], [I("robot", "toml", rr), I("meas", "csv", rm)], "result.json",
       ["--joint-angles", "latent"])
    sc("identify priors", idr + ["{@opts}"], [I("robot", "toml", rr + b"\n[[prior]]\nparameter = \"axis 6 direction\"\nsigma = 0.01\n\n[[prior]]\nparameter = \"joint 2 dh a\"\nvalue = 700\nsigma = 0.1\n\n[[prior]]\nparameter = \"target S1 x\"\nvalue = 0\nsigma = 1000\n"), I("meas", "csv", rm)], "result.json", [])
    sc("identify sa", idr + ["--length-unit", "m", "--poses", "{log}", "--angle-unit", "rad"],
       [I("robot", "toml", rr), I("meas", "text", fx("import/sa_export_m.txt")), I("log", "csv", fx("import/joint_log_rad.csv"))], "result.json")
    sc("identify sa one-name", idr + ["--sa-split", "_", "--poses", "{log}", "--angle-unit", "rad"],
       [I("robot", "toml", rr), I("meas", "text", fx("import/sa_one_name_unc.txt")), I("log", "csv", fx("import/joint_log_rad.csv"))], "result.json")
    sc("identify sa comma", idr + ["--sa-pose", "target", "--poses", "{log}", "--angle-unit", "rad"],
       [I("robot", "toml", rr), I("meas", "csv", fx("import/sa_comma_extras.txt")), I("log", "csv", fx("import/joint_log_rad.csv"))], "result.json")
    sc("identify delimited", idr + ["--format", "delimited", "--decimal-comma", "--length-unit", "in", "--columns",
                                    "pose=Point,joint=Axis,target=SMR,x=X [in],y=Y [in],z=Z [in],q1=A1,q2=A2,q3=A3,q4=A4,q5=A5,q6=A6"],
       [I("robot", "toml", rr), I("meas", "csv", fx("import/tracker_semicolon_in.csv"))], "result.json")
    # commanded columns (c1..cN) and reading noise: the latent joint angles, variance components, terms auto
    must(bin_, ["simulate", "--preset", "ur-like", "--seed", "3", "--readings", "--free-poses", "30", "--targets", "2",
                "--reading-noise-arcsec", "20", "--inject", "3:commanded=0.5", "--validation", "6", "--out-dir", P("cmd")])
    cr, cm, cv = R("cmd/robot.toml"), R("cmd/measurements.csv"), R("cmd/validation.csv")
    must(bin_, ["identify", "--robot", P("cmd/robot.toml"), "--measurements", P("cmd/measurements.csv"), "--out", P("latent.json"), "--quiet", "--joint-angles", "latent"])
    for lab, o in [("latent", ["--joint-angles", "latent"]), ("commanded", ["--terms", "commanded"]),
                   ("vc", ["--variance-components", "isotropic,repeatability"]), ("drift auto", ["--drift", "auto", "--drift-breaks", "auto"]),
                   ("terms auto", ["--terms", "auto", "--cv-folds", "3"])]:
        sc(f"identify {lab} (commanded)", idr + ["{@opts}"], [I("robot", "toml", cr), I("meas", "csv", cm)], "result.json", o)
    sc("verify latent", ["verify", "--robot", "{robot}", "--result", "{result}", "--measurements", "{meas}", "--out", "{out}"],
       [I("robot", "toml", cr), I("result", "json", R("latent.json")), I("meas", "csv", cv)], "verify.json")
    sc("report latent", ["report", "--result", "{result}", "--robot", "{robot}", "--out", "{out}"],
       [I("result", "json", R("latent.json")), I("robot", "toml", cr)], "report")
    sc("convert latent", ["convert", "--from", "{result}", "--robot", "{robot}", "--to", "json", "--out", "{out}"],
       [I("result", "json", R("latent.json")), I("robot", "toml", cr)], "conv.txt")
    sc("compensate latent", ["compensate", "--robot", "{robot}", "--result", "{result}", "--targets", "{targets}", "--out", "{out}"],
       [I("robot", "toml", cr), I("result", "json", R("latent.json")), I("targets", "csv", b"id,target,x,y,z\nA,S1,300,200,400\n")], "comp.csv")
    sc("study auto", ["study", "--config", "{study}", "--out", "{out}", "--threads", "1", "{@opts}"],
       [I("study", "toml", b"seed = 2\ntrials = 4\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nsigma = [0.01]\nposes = [4]\n")], "study",
       ["--trials", "auto", "--tolerance", "dir_urad=50,pos_mm=0.05"])
    must(bin_, ["simulate", "--robot", FIX / "ur5/robot.toml", "--readings", "--poses", "6", "--targets", "1", "--noise", "0.01",
                "--validation", "3", "--seed", "2", "--out-dir", P("ur5sim")])
    must(bin_, ["identify", "--robot", FIX / "ur5/robot-urdf.toml", "--measurements", P("ur5sim/measurements.csv"), "--out", P("ur5.json"), "--quiet"])
    u = fx("ur5/robot-urdf.toml")
    sc("convert update", ["convert", "--from", "{result}", "--robot", "{robot}", "--to", "urdf", "--update", "{ur5}", "--out", "{out}", "{@opts}"],
       [I("result", "json", R("ur5.json")), I("robot", "toml", u), I("ur5", "text", fx("ur5/ur5.urdf"))], "out.urdf", ["--tip", "tool0"])
    sc("identify urdf", idr, [I("robot", "toml", u), I("ur5", "text", fx("ur5/ur5.urdf")), I("meas", "csv", R("ur5sim/measurements.csv"))], "result.json")
    sc("verify urdf", ["verify", "--robot", "{robot}", "--result", "{result}", "--measurements", "{meas}", "--out", "{out}"],
       [I("robot", "toml", u), I("ur5", "text", fx("ur5/ur5.urdf")), I("result", "json", R("ur5.json")), I("meas", "csv", R("ur5sim/validation.csv"))], "verify.json")
    sc("iso plan orientation", ["iso9283", "plan", "--robot", "{robot}", "--out", "{out}", "{@opts}"], [I("robot", "toml", tool_robot)], "test.csv",
       ["--cycles", "2", "--cube", "100", "--orientation", "0,180,0", "--tool", "g"])
    sc("iso evaluate result", ["iso9283", "evaluate", "--robot", "{robot}", "--measurements", "{meas}", "--commanded", "{test}", "--result", "{result}", "--out", "{out}", "{@opts}"],
       [I("robot", "toml", R("isosim/robot.toml")), I("meas", "csv", R("isosim/iso.csv")), I("test", "csv", R("iso-test.csv")), I("result", "json", R("exr-chain.json"))], "iso.json", ["--drift-cycles", "2"])
    vr = ["verify", "--robot", "{robot}", "--result", "{result}", "--measurements", "{meas}", "--out", "{out}", "{@opts}"]
    sc("verify", vr, [I("robot", "toml", rr), I("result", "json", R("exr-chain.json")), I("meas", "csv", rv)], "verify.json", ["--worst", "3"])
    sc("verify terms", vr, [I("robot", "toml", rr), I("result", "json", R("exr-terms.json")), I("meas", "csv", rv)], "verify.json", [])
    sc("verify sweeps", vr, [I("robot", "toml", er), I("result", "json", R("ex-chain.json")), I("meas", "csv", ev)], "verify.json", [])
    cp = ["compensate", "--robot", "{robot}", "--result", "{result}", "--targets", "{targets}", "--out", "{out}", "{@opts}"]
    sc("compensate", cp, [I("robot", "toml", er), I("result", "json", R("ex-chain.json")),
                          I("targets", "csv", b"id,target,x,y,z\nA,S1,700,100,900\nB,S2,650,-50,1000\nC,S1,800,0,1100\n")], "comp.csv", [])
    sc("compensate seeded", cp, [I("robot", "toml", er), I("result", "json", R("ex-chain.json")),
                                 I("targets", "csv", b"id,target,x,y,z,q1,q2,q3,q4,q5,q6,dir1,dir2,dir3,dir4,dir5,dir6\nA,S1,700,100,900,10,-20,15,20,40,0,1,1,-1,1,1,1\n")], "comp.csv", [])
    sc("compensate poses", cp, [I("robot", "toml", tool_robot), I("result", "json", R("ex-chain.json")),
                                I("targets", "csv", b"id,tool,x,y,z,rx,ry,rz\nA,g,700,100,900,10,20,30\nB,g,650,-50,1000,0,90,0\n")], "comp.csv", ["--tol-um", "1"])
    sc("compensate quat", cp, [I("robot", "toml", tool_robot), I("result", "json", R("ex-chain.json")),
                               I("targets", "csv", b"id,tool,x,y,z,qw,qx,qy,qz\nA,g,700,100,900,1,0,0,0\n")], "comp.csv", [])
    sc("compensate terms", cp, [I("robot", "toml", rr), I("result", "json", R("exr-terms.json")),
                                I("targets", "csv", b"id,target,x,y,z\nA,S1,700,100,900\n")], "comp.csv", [])
    for to in ["dh", "mdh", "dh-deltas", "urdf", "json", "joint-table"]:
        sc(f"convert {to}", ["convert", "--from", "{result}", "--robot", "{robot}", "--to", to, "--out", "{out}", "{@opts}"],
           [I("result", "json", R("exr-terms.json") if to == "joint-table" else R("exr-chain.json")), I("robot", "toml", rr)], "conv.txt", [])
    sc("convert base", ["convert", "--from", "{result}", "--robot", "{robot}", "--out", "{out}", "{@opts}"],
       [I("result", "json", R("exr-chain.json")), I("robot", "toml", rr)], "conv.txt", ["--to", "dh", "--frame", "base", "--compare-nominal"])
    sc("simulate", ["simulate", "--robot", "{robot}", "--out-dir", "{out}", "{@opts}"], [I("robot", "toml", er)], "sim",
       ["--poses", "4", "--validation", "2", "--seed", "3", "--noise", "0.01", "--targets", "2"])
    sc("simulate readings", ["simulate", "--robot", "{robot}", "--out-dir", "{out}", "{@opts}"], [I("robot", "toml", rr)], "sim",
       ["--readings", "--free-poses", "6", "--validation", "2", "--inject", "2:scale=3e-4"])
    sc("simulate drift", ["simulate", "--robot", "{robot}", "--out-dir", "{out}", "{@opts}"], [I("robot", "toml", rr)], "sim",
       ["--readings", "--poses", "4", "--validation", "2", "--drift-mm", "0.01", "--drift-poses", "3", "--pose-repeatability", "0.01"])
    sc("simulate preset", ["simulate", "--out-dir", "{out}", "{@opts}"], [], "sim", ["--preset", "industrial6", "--poses", "4", "--validation", "2"])
    sc("simulate plan", ["simulate", "--robot", "{robot}", "--plan", "{plan}", "--out-dir", "{out}", "{@opts}"],
       [I("robot", "toml", plan_robot), I("plan", "csv", R("plan.csv"))], "sim", ["--validation", "2"])
    sc("simulate iso", ["simulate", "--robot", "{robot}", "--iso", "{test}", "--out-dir", "{out}", "{@opts}"],
       [I("robot", "toml", plan_robot), I("test", "csv", R("iso-test.csv"))], "sim", ["--repeatability", "0.01", "--bias", "0.02"])
    pl = ["plan", "--robot", "{robot}", "--out", "{out}", "{@opts}"]
    sc("plan sweeps", pl, [I("robot", "toml", plan_robot)], "plan.csv", ["--mode", "sweeps", "--budget", "18", "--iterations", "1", "--candidates", "1", "--validation-poses", "4"])
    sc("plan free", pl, [I("robot", "toml", plan_robot)], "plan.csv", ["--mode", "free", "--budget", "18", "--iterations", "1", "--candidates", "1", "--validation-poses", "4"])
    sc("plan targets", pl + ["--targets", "{targets}"], [I("robot", "toml", plan_robot), I("targets", "toml", targets.encode())], "plan.csv",
       ["--mode", "sweeps", "--budget", "18", "--iterations", "1", "--candidates", "1", "--validation-poses", "4"])
    rp = ["report", "--result", "{result}", "--out", "{out}", "{@opts}"]
    sc("report", rp, [I("result", "json", R("exr-chain.json"))], "report", [])
    sc("report terms meta", rp + ["--robot", "{robot}", "--meta", "{meta}"],
       [I("result", "json", R("exr-terms.json")), I("robot", "toml", rr), I("meta", "toml", fx("example/report-meta.toml"))], "report", ["--tolerance", "0.5"])
    sc("report verify", rp + ["--verify", "{verify}", "--robot", "{robot}"],
       [I("result", "json", R("exr-chain.json")), I("verify", "json", R("verify.json")), I("robot", "toml", rr)], "report", [])
    sc("report iso", rp + ["--iso", "{iso}"], [I("result", "json", R("exr-chain.json")), I("iso", "json", R("iso.json"))], "report",
       ["--iso-rp", "0.05", "--iso-ap", "0.1"])
    sc("iso plan", ["iso9283", "plan", "--robot", "{robot}", "--out", "{out}", "{@opts}"], [I("robot", "toml", plan_robot)], "test.csv", ["--cycles", "3"])
    sc("iso plan result", ["iso9283", "plan", "--robot", "{robot}", "--result", "{result}", "--out", "{out}", "{@opts}"],
       [I("robot", "toml", er), I("result", "json", R("ex-chain.json"))], "test.csv", ["--cycles", "2", "--cube", "200"])
    sc("iso evaluate", ["iso9283", "evaluate", "--robot", "{robot}", "--measurements", "{meas}", "--commanded", "{test}", "--out", "{out}", "{@opts}"],
       [I("robot", "toml", R("isosim/robot.toml")), I("meas", "csv", R("isosim/iso.csv")), I("test", "csv", R("iso-test.csv"))], "iso.json", ["--drift-cycles", "3"])
    st = ["study", "--config", "{study}", "--out", "{out}", "--threads", "1", "{@opts}"]
    sc("study preset", st, [I("study", "toml", b"seed = 2\ntrials = 2\nestimators = [\"chain\", \"circle\"]\nvalidation_poses = 3\n[grid]\nsigma = [0.01]\nposes = [5]\ntargets = [2]\n")], "study", [])
    (d / "robot.toml").write_bytes(rr)
    sc("study robot", st, [I("study", "toml", b"seed = 3\ntrials = 1\nrobot_file = \"robot.toml\"\nestimators = [\"closed-form\", \"chain\"]\nvalidation_poses = 2\n[grid]\nsigma = [0.02, 0.05]\nposes = [4]\nreadings = [true]\n"),
                           I("robot", "toml", rr)], "study", [])
    sc("study merge", ["study", "merge", "{dir}", "--out", "{out}"],
       [I("partials-0-of-2", "json", R("shards/partials-0-of-2.json")), I("partials-1-of-2", "json", R("shards/partials-1-of-2.json"))], "merged")
    sc("study plan", ["study", "plan", "--config", "{study}", "--out", "{out}", "{@opts}"], [I("study", "toml", R("cfg.toml"))], "specs", ["--shards", "2"])
    sc("study run", ["study", "run", "{spec}", "--out", "{out}", "--threads", "1"], [I("spec", "json", R("specs/shard-1-of-2.json"))], "run")
    return S


def help_opts(bin_, sub):
    o = run(bin_, sub.split() + ["--help"])
    out = []
    for l in o.stdout.decode().splitlines():
        m = re.match(r"\s+(?:-\w, )?(--[\w-]+)( <)?", l)
        if m and m.group(1) not in ("--help", "--out", "--out-dir", "--robot", "--result", "--measurements", "--config",
                                    "--from", "--plan", "--iso", "--verify", "--meta", "--commanded", "--update", "--poses", "--targets"):
            out.append(m.group(1))
    return out


# ---------------------------------------------------------------- checks

# The warning of a study that may run long (src/cli/study.rs warn_long).
LONG_STUDY = "axcal: warning: this study may fit up to "

NONFINITE = re.compile(r"(?<![A-Za-z_])(nan|NaN|inf|-inf|Infinity|infinity)(?![A-Za-z_])")


def check_out(p, copied=""):
    """A problem of output `p` (a file, or every file of a folder), or None.
    `copied`: the inputs' text; a URDF's `name="value"` attribute found
    there as it is may hold a non-finite number (`convert --update` copies
    what kinematics does not read, `effort="inf"`, as urdfdom reads it)."""
    if p.is_dir():
        for f in sorted(p.rglob("*")):
            if f.is_file():
                r = check_out(f, copied)
                if r:
                    return r
        return None
    if not p.exists():
        return None
    b = p.read_bytes()
    try:
        t = b.decode()
    except UnicodeDecodeError:
        return None if p.suffix in (".png",) else f"{p.name}: not UTF-8"
    if p.suffix == ".json":
        try:
            json.loads(t)
        except Exception as e:
            return f"{p.name}: not JSON: {e}"
        return None  # nulls are judged by tests/fuzz.rs's documented table
    if p.suffix == ".urdf":
        t = re.sub(r'[\w:]+="[^"]*"', lambda a: "" if a.group(0) in copied else a.group(0), t)
    if p.suffix in (".csv", ".md", ".txt", ".toml", ".urdf"):
        m = NONFINITE.search(t)
        if m:
            i = m.start()
            return f"{p.name}: non-finite {m.group(0)!r} near {t[max(0, i-80):i+20]!r}"
    return None


def whole_table():
    """docs/formats.md's table "refusals without a line" (as tests/fuzz.rs
    reads it): per row, how the line begins (`FILE: `, `DIR: ` or an
    option's prefix) and the phrases it may hold."""
    t = (ROOT / "docs/formats.md").read_text()
    a = t.index("<!-- fuzz: refusals without a line -->")
    b = t.index("<!-- end -->", a)
    rows = []
    for l in t[a:b].splitlines():
        if not l.startswith("|") or l.startswith("|---") or "begins with" in l:
            continue
        cells = l.strip().strip("|").split("|")
        if len(cells) < 2:
            continue
        begin = re.findall(r"`([^`]*)`", cells[0])
        phrases = re.findall(r"`([^`]*)`", cells[1])
        if begin and phrases:
            rows.append((begin[0], phrases))
    if not rows:
        sys.exit("docs/formats.md: the table 'refusals without a line' is missing or empty")
    return rows


WHOLE = None


def message_problem(l, argv):
    """A number of more than 20 digits nobody typed, or a message cut."""
    if any(len(n) > 20 and not any(n in w for w in argv) for n in re.findall(r"\d+", l)):
        return "long number echoed"
    if l.endswith("\u2026"):
        return "message cut"
    return None


def names_typed(l, words):
    """The refusal is about what the options say (tests/fuzz.rs names_typed):
    an option they name, or a typed word (or an option's value) quoted."""
    if l.startswith("axcal: the following required arguments were not provided: --"):
        return True
    toks = set(re.split(r"[^\w-]", l))
    for w in words:
        opt, _, value = w.partition("=")
        if len(opt) > 2 and opt.startswith("--") and opt in toks:
            return True
        if w.startswith("-") and not w.startswith("--") and f"'{w[:2]}'" in l:
            return True
        if f"'{w}'" in l or (value and f"'{value}'" in l):
            return True
    return False


def refusal_problem(l, paths, d, mutated, words, argv):
    """The contract of an exit 2 (one line, warnings aside), or None.

    A mutated file: the line begins with that file's path and a line
    (`FILE:LINE: problem`), or with its path and a phrase of
    docs/formats.md's table of refusals without a line (`FILE: ...`), or
    (for a folder of partials) the run's folder and such a phrase, or an
    option's prefix and its documented phrase (an option the inputs make
    impossible). Naming another input (at its line) is a failure of its
    own kind, "names input X, not the mutated Y", to judge by hand: a
    mutation can make another file wrong (a robot file's joints against
    the measurement's columns), but the reader must be told which file
    to fix. Mutated options: the option's refusal (`axcal: ...` naming a
    typed option or word, or the parser's `error: ...`), or an input's
    refusal as above (an option may change how an input is read)."""
    global WHOLE
    if WHOLE is None:
        WHOLE = whole_table()
    m = message_problem(l, argv)
    if m:
        return m

    def whole(begin, rest):
        return any(b == begin and any(p in rest for p in ps) for b, ps in WHOLE)

    for b, ps in WHOLE:
        if not b.startswith("FILE") and not b.startswith("DIR") and l.startswith(b) and any(l[len(b):].startswith(p) for p in ps):
            return None
    if l.startswith(f"{d}: ") and whole("DIR: ", l[len(str(d)) + 2:]):
        return None
    named = None
    for n, p in sorted(paths.items(), key=lambda x: -len(str(x[1]))):
        if not l.startswith(f"{p}:"):
            continue
        rest = l[len(str(p)) + 1:]
        at_line = re.match(r"\d+: ", rest) is not None
        if not at_line and not (rest.startswith(" ") and whole("FILE: ", rest[1:])):
            return f"{n}: without a line (not a documented whole-file refusal)"
        named = n
        break
    if words is not None:
        # options mutated
        if named is not None:
            return None
        if l.startswith("axcal: ") and names_typed(l, words):
            return None
        if l.startswith("error: "):
            return None
        # an option naming a file that cannot be read: `PATH: problem`, PATH a typed word
        head = l.split(": ", 1)[0]
        if head and head in words:
            return None
        return "not a refusal of the typed options: " + l[:120]
    if named is None:
        return "refusal names no input" if not l.startswith("axcal: ") else "an 'axcal:' refusal after a file was mutated"
    # another input's line that quotes the mutated file's name is where that
    # name was written (a study's `robot_file = "robot.toml"` at its line,
    # the file missing: seed 17 #1135), and names the file to fix
    if named != mutated and not (mutated and (str(paths[mutated]) in l or f"'{paths[mutated].name}'" in l)):
        return f"names input {named}, not the mutated {mutated}"
    return None


def seconds_per_pose():
    """limits::STUDY_SECONDS_PER_POSE, read from src/limits.rs (the figure
    the warning's CPU time is computed with; one figure, never a copy)."""
    m = re.search(r"pub const STUDY_SECONDS_PER_POSE: f64 = ([0-9.eE+-]+);", (ROOT / "src/limits.rs").read_text())
    if not m:
        sys.exit("src/limits.rs: STUDY_SECONDS_PER_POSE not found")
    return float(m.group(1))


SPP = seconds_per_pose()


def study_estimate(se):
    """The CPU seconds a study's warning says its most work is (its
    "may fit up to W poses" times STUDY_SECONDS_PER_POSE), or None."""
    m = re.search(re.escape(LONG_STUDY) + r"([0-9][0-9.eE+]*) poses", se)
    return float(m.group(1)) * SPP if m else None


def allowed_cpu(estimate, limit_s):
    """The CPU a study that warned may take: twice its own estimate (the
    estimate is its most work, an adaptive study at its cap, at the slope
    measured for limits::STUDY_FIT_OVERHEAD_POSES; twice for a fit that
    costs more a pose than the measured ones) and 30 s, never below the
    campaign's --limit."""
    return max(limit_s, int(2 * estimate + 30))


def launch(bin_, argv, cwd, io, limit_s, long_cap=None, stdin=None, stderr_to=None, stdout_to=None):
    """Runs the binary once, standard output and error into files in `io`
    (outside the run's folder). A study (`long_cap` given) that warns it
    may run long has its CPU limit raised, while it runs, to
    [`allowed_cpu`] of its own estimate; beyond `long_cap` it is stopped
    at once ("beyond": the caller runs it smaller). Returns (exit status,
    or "timeout" / "beyond"; stdout; stderr; wall s; the CPU limit used;
    the estimate or None)."""
    io.mkdir(parents=True, exist_ok=True)
    so_p, se_p = io / "stdout", io / "stderr"
    lim = limit_s

    # the hard limit leaves room for the soft one to be raised (no privilege needed)
    hard = max(limit_s, long_cap or 0) + 5

    def pre():
        os.nice(19)
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))
        resource.setrlimit(resource.RLIMIT_CPU, (limit_s, hard))

    t0 = time.time()
    est = None
    with open(stdout_to or so_p, "wb") as so, open(stderr_to or se_p, "wb") as se:
        pr = subprocess.Popen([bin_] + argv, cwd=cwd, preexec_fn=pre, stdout=so, stderr=se,
                              stdin=subprocess.PIPE if stdin is not None else subprocess.DEVNULL)
    if stdin is not None:
        def feed():
            try:
                pr.stdin.write(stdin)
                pr.stdin.close()
            except OSError:
                pass
        import threading
        threading.Thread(target=feed, daemon=True).start()
    while True:
        try:
            code = pr.wait(timeout=0.1)
            break
        except subprocess.TimeoutExpired:
            pass
        if long_cap is not None and est is None and stderr_to is None:
            e = study_estimate(se_p.read_bytes().decode("utf-8", "replace"))
            if e is not None:
                est = e
                want = allowed_cpu(e, limit_s)
                if want > long_cap:
                    pr.kill()
                    pr.wait()
                    code = "beyond"
                    break
                if want > lim:
                    lim = want
                    try:
                        resource.prlimit(pr.pid, resource.RLIMIT_CPU, (lim, hard))
                    except OSError:
                        pass
        if time.time() - t0 > lim * 4:
            pr.kill()
            pr.wait()
            code = "timeout"
            break
    if code in (-24, -9) and code != "beyond":
        code = "timeout"  # SIGXCPU at the soft limit, SIGKILL at the hard one
    rd = lambda f, q: (q.read_bytes().decode("utf-8", "replace") if f is None else "")
    return code, rd(stdout_to, so_p), rd(stderr_to, se_p), time.time() - t0, lim, est


def smaller_study(argv):
    """A study's command line at one trial a grid point (its --trials,
    --tolerance and --shard dropped): what a study too long for the
    campaign is run as instead, so that a hang in it still shows."""
    out, skip = [], False
    for w in argv:
        if skip:
            skip = False
            continue
        if w in ("--trials", "--tolerance", "--shard"):
            skip = True
            continue
        if w.startswith(("--trials=", "--tolerance=", "--shard=")):
            continue
        out.append(w)
    return out + ["--trials", "1"]


def place_out(how, out, d, paths):
    """Puts something at the output path (an output mutation); the path to
    give the run."""
    real = [p for p in paths.values() if p.is_file() and not p.is_symlink()]
    inp = real[0] if real else None
    if how in ("input", "input-dotdot", "input-linkdir", "hardlink") and inp is None:
        how = "noparent"
    if how == "dir":
        out.mkdir()
        (out / "keep.txt").write_bytes(b"keep\n")
    elif how == "fifo":
        os.mkfifo(out)
    elif how == "symlink":
        (d / "elsewhere.txt").write_bytes(b"keep\n")
        out.symlink_to(d / "elsewhere.txt")
    elif how == "dangling":
        out.symlink_to(d / "nowhere" / out.name)
    elif how == "noparent":
        return str(d / "nowhere" / out.name)
    elif how == "readonly" or how == "file":
        out.write_bytes(b"keep\n")
        if how == "readonly":
            os.chmod(out, 0o444)
    elif how == "input":
        return str(inp)
    elif how == "input-dotdot":
        (d / "sub").mkdir()
        return f"{d}/sub/../{inp.name}"
    elif how == "input-linkdir":
        (d / "ln").symlink_to(d)
        return f"{d}/ln/{inp.name}"
    elif how == "hardlink":
        os.link(inp, out)
    elif how == "slash":
        return str(out) + "/"
    elif how == "inputs-dir":
        return str(d)
    elif how == "symlink-dir":
        (d / "target").mkdir()
        out.symlink_to(d / "target")
    return str(out)


def out_intact(how, out, d):
    """What an output mutation put in place is still there as it was (None), or what changed."""
    if how == "dir":
        return None if out.is_dir() and not out.is_symlink() and (out / "keep.txt").read_bytes() == b"keep\n" else "the folder at --out changed"
    if how == "fifo":
        import stat
        return None if stat.S_ISFIFO(os.lstat(out).st_mode) else "the FIFO at --out was replaced"
    if how in ("symlink", "dangling", "symlink-dir"):
        if not out.is_symlink():
            return "the link at --out was replaced"
        if how == "symlink" and (d / "elsewhere.txt").read_bytes() != b"keep\n":
            return "written through the link at --out"
    if how in ("readonly", "file"):
        return None if out.is_file() and out.read_bytes() == b"keep\n" else f"the {how} file at --out was replaced"
    return None


def keep_run(d, k):
    """Copies the run's folder for a look by hand: links as links, no FIFO,
    a sparse file as a note."""
    import stat
    k.mkdir(parents=True)
    for f in d.rglob("*"):
        rel = k / f.relative_to(d)
        st = os.lstat(f)
        if stat.S_ISLNK(st.st_mode):
            rel.parent.mkdir(parents=True, exist_ok=True)
            rel.symlink_to(os.readlink(f))
        elif stat.S_ISDIR(st.st_mode):
            rel.mkdir(parents=True, exist_ok=True)
        elif stat.S_ISREG(st.st_mode):
            rel.parent.mkdir(parents=True, exist_ok=True)
            if st.st_size > 100 << 20:
                rel.write_text(f"a sparse file of {st.st_size} bytes\n")
            else:
                shutil.copy2(f, rel)
        else:
            rel.parent.mkdir(parents=True, exist_ok=True)
            rel.write_text(f"not a file (mode {st.st_mode:o})\n")


def one(bin_, sc, which, mutated, argv_words, desc, work, keep, limit_s, out_how=None, std=None, long_cap=300):
    """One run: `which` the mutated input (-1 the options, -2 none, -3 the
    output's path: `out_how`); `std` "stderr-full" or "stdout-full" runs it
    a second time with that stream at /dev/full."""
    d = Path(tempfile.mkdtemp(dir=work))
    io = Path(str(d) + ".io")
    paths, named, stdin = {}, {}, None
    for i, (name, kind, b) in enumerate(sc["inputs"]):
        ext = {"csv": "csv", "toml": "toml", "json": "json", "text": "txt"}[kind]
        if name == "ur5":
            ext = "urdf"
        p = d / (name + "." + ext)
        m = mutated if i == which else b
        if isinstance(m, Placed):
            place(p, m, d)
            if m.how == "stdin":
                stdin = m.data
        else:
            p.write_bytes(m)
        paths[name] = p
        named[name] = Path("-") if isinstance(m, Placed) and m.how == "stdin" else p
    out = d / sc["out"]
    out_arg = place_out(out_how, out, d, paths) if out_how else str(out)
    argv = []
    for a in sc["argv"]:
        if a == "{@opts}":
            argv += argv_words
            continue
        a = a.replace("{out}", out_arg).replace("{dir}", str(d))
        for n, p in named.items():
            a = a.replace("{" + n + "}", str(p))
        argv.append(a)
    if stdin is not None and not any(a == "-" for a in argv):
        stdin = None  # an input read through another (a URDF beside its robot file): simply missing

    study = sc.get("sub") == "study"
    code, so, se, dt, lim, est = launch(bin_, argv, d, io, limit_s, long_cap if study else None, stdin)
    note = None
    if study and code in ("beyond", "timeout"):
        # A study the campaign cannot run whole (its own estimate beyond
        # --long-cap, or past --limit without a warning: a study under
        # limits::STUDY_WARN_WORK may take ten CPU-minutes) is run again at
        # one trial a grid point, every grid point and estimator still
        # fitted, under the same rule: a hang shows there, and a timeout
        # there is a failure. Only a study too long even so is left
        # unchecked, counted and listed in the summary (never passed).
        first = (code, est)
        small = smaller_study(argv)
        shutil.rmtree(out, ignore_errors=True) if out.is_dir() else None
        code, so, se, dt, lim, est = launch(bin_, small, d, io, limit_s, long_cap, stdin)
        note = f"rerun at 1 trial (first run: {first[0]}, estimate {first[1] and round(first[1])} s)"
        argv = small
    prob = None
    if code == 0:
        copied = "".join(b.decode("utf-8", "replace") for _, kind, b in sc["inputs"] if kind == "text" and isinstance(b, bytes))
        if which >= 0 and isinstance(mutated, bytes):
            copied += mutated.decode("utf-8", "replace")
        prob = check_out(Path(out_arg.rstrip("/")), copied) if out_how not in ("inputs-dir",) else None
        if out_how and out_how not in OUT_MAY_WRITE and not (out_how == "noparent" and "." not in sc["out"]):
            prob = prob or f"exit 0 with --out {out_how}"
        if not prob and NONFINITE.search(so):
            prob = "stdout non-finite: " + so[:200]
    elif code == 2:
        ls = [l for l in se.splitlines() if not l.startswith("axcal: warning:")]
        if "panicked" in se:
            prob = "panic text"
        elif len(ls) != 1:
            prob = f"{len(ls)} stderr lines"
        elif out_how:
            l = ls[0]
            prob = message_problem(l, argv) or (None if l.startswith("axcal: ") or l.startswith(str(d)) else "not a refusal: " + l[:120])
        else:
            names = [n for n, _, _ in sc["inputs"]]
            mutated_name = names[which] if which >= 0 else None
            prob = refusal_problem(ls[0], named, d, mutated_name, argv_words if which == -1 else None, argv)
    elif code == "beyond":
        note = (note or "") + "; unchecked: beyond --long-cap even at 1 trial"
    elif code == "timeout":
        prob = f"over {lim} s CPU ({dt:.0f} s wall)" + (f", its own estimate {est:.0f} s" if est else "") + (f"; {note}" if note else "")
    else:
        prob = f"exit {code}"
    if prob is None and std and code in (0, 2):
        # the same run with a standard stream at /dev/full (docs/guide.md):
        # stderr refused -> the same exit, quietly; stdout refused -> 0, 1 or 2
        shutil.rmtree(out, ignore_errors=True) if out.is_dir() and not out.is_symlink() and out_how is None else None
        if out.is_file() and out_how is None:
            out.unlink()
        full = {"stderr_to" if std == "stderr-full" else "stdout_to": "/dev/full"}
        c2, _, se2, _, _, _ = launch(bin_, argv, d, io, limit_s, None, stdin, **full)
        if std == "stderr-full" and c2 != code:
            prob = f"stderr at /dev/full: exit {c2}, not {code}"
        elif std == "stdout-full" and c2 not in (0, 1, 2):
            prob = f"stdout at /dev/full: exit {c2}"
        elif std == "stdout-full" and "panicked" in se2:
            prob = "stdout at /dev/full: panic text"
    if prob is None:
        for i, (name, kind, b) in enumerate(sc["inputs"]):
            want = mutated if i == which else b
            if isinstance(want, Placed):
                r = placed_intact(paths[name], want, d)
                if r:
                    prob = f"input {name}: {r}"
            elif not paths[name].is_file() or paths[name].is_symlink() or paths[name].read_bytes() != want:
                prob = f"input {name} changed"
        if out_how and not prob:
            r = out_intact(out_how, out, d)
            if r:
                prob = r
        for f in d.rglob("*"):
            if ".tmp" in f.name:
                prob = f"temp file left: {f.name}"
    # the refusal's form, for a look by hand (FILE:LINE, FILE:, axcal:)
    form = None
    if code == 2:
        l = [l for l in se.splitlines() if not l.startswith("axcal: warning:")][:1]
        l = l[0] if l else ""
        for n, p in named.items():
            if l.startswith(str(p) + ":"):
                rest = l[len(str(p)) + 1:]
                form = f"{n}:LINE" if re.match(r"\d+:", rest) else f"{n}:whole"
        form = form or ("axcal" if l.startswith("axcal:") else "other")
    res = dict(label=sc["label"], desc=desc, code=code, dt=dt, prob=prob, form=form, note=note,
               first=(se.splitlines() or [""])[-1][:300].replace(str(d), "D"), argv=argv)
    if prob or (note and "unchecked" in note):
        k = Path(keep) / f"{sc['label'].replace(' ', '_')}-{os.getpid()}-{time.time_ns()}"
        keep_run(d, k)
        (k / "cmd.json").write_text(json.dumps(dict(argv=argv, desc=desc, stderr=se[-3000:], code=str(code), note=note)))
        if stdin is not None:
            (k / "stdin").write_bytes(stdin)
        res["kept"] = str(k)
    for f in list(d.rglob("*")):
        try:
            if f.is_dir() and not f.is_symlink():
                os.chmod(f, 0o755)
        except OSError:
            pass
    shutil.rmtree(d, ignore_errors=True)
    shutil.rmtree(io, ignore_errors=True)
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=str(ROOT / "target/release/axcal"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--start", type=int, default=0, help="the first run's index")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", default="")
    ap.add_argument("--pick", default="",
                    help="run only the runs whose scenario's label matches (regex), numbered and drawn as in the whole campaign: reproduces a seed's finds in part")
    ap.add_argument("--stack", action="store_true", help="stack mutations (each further one with probability 1/2)")
    ap.add_argument("--keep", default="/tmp/axcal-campaign-fail")
    ap.add_argument("--log", default="")
    ap.add_argument("--limit", type=int, default=60, help="CPU seconds a run may take")
    ap.add_argument("--long-cap", type=int, default=300,
                    help="CPU seconds a study that warned it may run long may be given (twice its own estimate); beyond, it runs at 1 trial")
    a = ap.parse_args()
    bin_ = str(Path(a.bin).resolve())
    work = tempfile.mkdtemp(prefix="axcal-campaign-")
    S = setup(bin_, Path(work) / "setup")
    if a.only:
        S = [s for s in S if re.search(a.only, s["label"])]
    subs = {}
    for s in S:
        sub = " ".join(w for w in s["argv"][:2] if not w.startswith("-") and not w.startswith("{"))
        subs.setdefault(sub, help_opts(bin_, sub))
        s["sub"] = sub
    # every scenario unmutated first: exit 0 (a scenario its own options
    # make impossible would fail every run, or pass them for the wrong reason)
    for sc in S:
        if a.pick and not re.search(a.pick, sc["label"]):
            continue
        r = one(bin_, sc, -2, None, list(sc["opts"] or []), "unmutated", work, a.keep, a.limit)
        if r["code"] != 0 or r["prob"]:
            sys.exit(f"scenario {sc['label']} unmutated: exit {r['code']}, {r['prob']}: {r['first']}")

    def draw(i):
        """Run i's mutation, from its own stream (seed, i): drawn in the
        worker. Since session 16 (camp8) a run may instead put something at
        the output's path (6 %), place an input otherwise than as a file of
        its bytes or give it bytes no text mutation makes (12 % of the
        input mutations, [`fs_mut`]), and 4 % of runs are run again with
        standard error or output at /dev/full: seeds up to 16 drew from the
        file before that change (git history)."""
        rng = random.Random(a.seed * 1_000_003 + i)
        sc = S[i % len(S)]
        std = rng.choice(["stderr-full", "stdout-full"]) if rng.random() < 0.04 else None
        tag = f" [{std}]" if std else ""
        words = list(sc["opts"] or [])
        if rng.random() < 0.06:
            how = rng.choice(OUT_FILE if "." in sc["out"] else OUT_DIR)
            return sc, -3, None, words, f"#{i} --out: {how}{tag}", how, std
        n_in = len(sc["inputs"]) + (1 if sc["opts"] is not None else 0)
        which = rng.randrange(n_in)
        if which == len(sc["inputs"]):
            words, desc = opt_mut(rng, words, subs[sc["sub"]])
            return sc, -1, None, words, f"#{i} opts: {desc}{tag}", None, std
        name, kind, b = sc["inputs"][which]
        if rng.random() < 0.12:
            m, desc = fs_mut(rng, b)
            return sc, which, m, words, f"#{i} {name}: {desc}{tag}", None, std
        m, desc = MUT[kind](rng, b)
        while a.stack and rng.random() < 0.5 and len(m) < 4_000_000:
            m, d2 = MUT[kind](rng, m)
            desc += " + " + d2
        return sc, which, m, words, f"#{i} {name}: {desc}{tag}", None, std

    def job(i):
        sc, which, m, words, desc, how, std = draw(i)
        return one(bin_, sc, which, m, words, desc, work, a.keep, a.limit, out_how=how, std=std, long_cap=a.long_cap)

    Path(a.keep).mkdir(parents=True, exist_ok=True)
    logf = open(a.log, "a") if a.log else None
    t0 = time.time()
    stats = {}
    fails = 0
    unchecked = []
    with cf.ThreadPoolExecutor(a.jobs) as ex:
        idx = [i for i in range(a.start, a.start + a.runs) if not a.pick or re.search(a.pick, S[i % len(S)]["label"])]
        futs = [ex.submit(job, i) for i in idx]
        for f in cf.as_completed(futs):
            r = f.result()
            st = stats.setdefault(r["label"], [0, 0.0, 0, 0.0])
            st[0] += 1
            st[1] += r["dt"]
            st[3] = max(st[3], r["dt"])
            if r["prob"]:
                st[2] += 1
                fails += 1
                print(f"FAIL {r['label']}: {r['desc']}: {r['prob']}: {r['first']} ({r.get('kept')})", flush=True)
            if r.get("note") and "unchecked" in r["note"]:
                unchecked.append(f"{r['label']}: {r['desc']} ({r.get('kept')})")
            if logf:
                logf.write(json.dumps({k: v for k, v in r.items() if k != "argv"}) + "\n")
    print(f"seed {a.seed}: {len(idx)} runs in {time.time()-t0:.0f} s, {fails} failures")
    for k, (n, t, fl, mx) in sorted(stats.items()):
        print(f"  {k}: {n} runs, {t:.0f} s, max {mx:.1f} s, {fl} failures")
    # never passed silently: a study too long for --long-cap even at one trial
    print(f"  unchecked (a study beyond --long-cap {a.long_cap} s even at 1 trial): {len(unchecked)}")
    for u in unchecked:
        print(f"    {u}")
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
