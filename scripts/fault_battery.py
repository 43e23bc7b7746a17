#!/usr/bin/env python3
"""Fault and bad-input battery for the `adacred` CLI (standard library only).

    python3 scripts/fault_battery.py [--bin PATH] [--out DIR] [--only GROUP[,GROUP]] [--timeout S]

Every case runs in its own temporary directory (cwd = that directory, so the file names the
user typed are the ones the messages should name), under a per-case timeout (a timeout is a
HANG), and is classified:

  GOOD  bad input -> exit 2 with a stderr message naming the file/flag and what is wrong;
        good input -> exit 0 and the expected effect; kills -> no mixed state.
  WEAK  handled without a crash, but the message does not name the file/field, is misleading,
        the exit code is not the expected one, ... (one-line reason).
  BAD   panic (exit 101 / "panicked at"), abort or signal, hang, exit 0 on clearly bad input,
        a mixed / stale dataset graded, lost data.

Cases are data: `Case(group, name, cmd, setup=..., expect="err"|"ok"|"any", must=[...],
check=...)` or a `custom` function for multi-step cases (kills, reruns). `must` entries are
substrings (case-insensitive) the stderr message has to contain for GOOD; a tuple entry means
"any one of these". Writes DIR/battery.jsonl (one JSON object per case) and exits 1 if any BAD.
"""

import argparse
import glob
import hashlib
import json
import os
import re
import resource
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time

GOOD, WEAK, BAD = "GOOD", "WEAK", "BAD"
DEFAULT_TIMEOUT = 60.0
TEMP_GLOB = ".*.tmp-*"

# --------------------------------------------------------------------------------------------
# running


class Res:
    def __init__(self, cmd, rc, out, err, secs, timed_out, first_err, killed_silent=False,
                 killed_after_progress=False):
        self.cmd, self.rc, self.out, self.err = cmd, rc, out, err
        self.secs, self.timed_out, self.first_err = secs, timed_out, first_err
        self.killed_silent = killed_silent
        self.killed_after_progress = killed_after_progress

    def head(self, n=4):
        lines = [l for l in (self.err or "").splitlines() if l.strip()]
        if not lines:
            lines = [l for l in (self.out or "").splitlines() if l.strip()]
        return "\n".join(lines[:n])


class Runner:
    def __init__(self, binary, timeout, mem_gb):
        self.bin = binary
        self.timeout = timeout
        self.mem = int(mem_gb * (1 << 30)) if mem_gb else None

    def limits(self):
        """In the child: cap the address space, so that a huge allocation fails inside the
        process (an abort, which the battery reports) instead of pushing the machine into OOM."""
        if self.mem:
            resource.setrlimit(resource.RLIMIT_AS, (self.mem, self.mem))

    def wait_bin(self):
        for _ in range(120):
            if os.path.isfile(self.bin) and os.access(self.bin, os.X_OK):
                return
            time.sleep(5)
        sys.exit(f"binary {self.bin} missing")

    def argv(self, cmd):
        return [self.bin if c == "adacred" else c for c in cmd]

    def run(self, cmd, cwd, timeout=None, silent_limit=None, progress_grace=None, env=None,
            stdin_data=None):
        """Run `cmd` (first word "adacred" = the binary) in cwd. silent_limit: kill (and flag)
        when nothing reached stderr after that many seconds; progress_grace: once something
        reached stderr, let it run at most that much longer (then kill, not a hang)."""
        self.wait_bin()
        timeout = timeout or self.timeout
        ofile = open(os.path.join(cwd, ".battery.stdout"), "w+b")
        efile = open(os.path.join(cwd, ".battery.stderr"), "w+b")
        t0 = time.time()
        p = subprocess.Popen(self.argv(cmd), cwd=cwd, stdout=ofile, stderr=efile,
                             stdin=subprocess.PIPE if stdin_data else subprocess.DEVNULL,
                             env=env, start_new_session=True, preexec_fn=self.limits)
        if stdin_data:
            try:
                p.stdin.write(stdin_data)
                p.stdin.close()
            except OSError:
                pass
        first_err, timed_out, killed_silent, killed_progress = None, False, False, False
        while True:
            rc = p.poll()
            now = time.time() - t0
            if first_err is None and os.fstat(efile.fileno()).st_size > 0:
                first_err = now  # first progress / note / error on stderr (stdout results do not count)
            if rc is not None:
                break
            if silent_limit is not None and first_err is None and now > silent_limit:
                killed_silent = True
                self._kill(p)
                break
            if progress_grace is not None and first_err is not None and now > first_err + progress_grace:
                killed_progress = True
                self._kill(p)
                break
            if now > timeout:
                timed_out = True
                self._kill(p)
                break
            time.sleep(0.02)
        rc = p.wait()
        secs = time.time() - t0
        ofile.seek(0)
        efile.seek(0)
        out = ofile.read().decode("utf-8", "replace")
        err = efile.read().decode("utf-8", "replace")
        ofile.close()
        efile.close()
        for f in (".battery.stdout", ".battery.stderr"):
            try:
                os.unlink(os.path.join(cwd, f))
            except OSError:
                pass
        return Res(cmd, rc, out, err, secs, timed_out, first_err, killed_silent, killed_progress)

    @staticmethod
    def _kill(p):
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except OSError:
            pass


# --------------------------------------------------------------------------------------------
# verdicts


def crash_verdict(r):
    if r.timed_out:
        return BAD, f"hang: killed after {r.secs:.0f} s"
    if "panicked at" in r.err or r.rc == 101:
        return BAD, "panic: " + first_line(r.err, "panicked")
    if r.rc < 0:
        return BAD, f"killed by signal {-r.rc}"
    if r.rc in (134, 137, 139):
        return BAD, f"abort/signal exit {r.rc}: " + first_line(r.err)
    return None


def first_line(text, key=None):
    for l in (text or "").splitlines():
        if l.strip() and (key is None or key in l):
            return l.strip()[:160]
    return ""


def missing_substrings(text, must):
    low = (text or "").lower()
    miss = []
    for m in must or []:
        alts = m if isinstance(m, (tuple, list)) else (m,)
        if not any(a.lower() in low for a in alts):
            miss.append("|".join(alts))
    return miss


def error_verdict(r, must, rc_expected=2):
    """Verdict of a case whose input is bad."""
    c = crash_verdict(r)
    if c:
        return c
    if r.rc == 0:
        return BAD, "exit 0 on bad input"
    miss = missing_substrings(r.err, must)
    if not r.err.strip():
        return WEAK, f"exit {r.rc} with nothing on stderr"
    if r.rc != rc_expected:
        extra = f"; message lacks {', '.join(miss)}" if miss else ""
        return WEAK, f"exit {r.rc}, expected {rc_expected}{extra}: {first_line(r.err)}"
    if miss:
        return WEAK, f"message lacks {', '.join(miss)}: {first_line(r.err)}"
    q = message_quality(r.err)
    if q:
        return WEAK, q
    return GOOD, ""


def repeated_chunk(line, n=40):
    for i in range(0, max(0, len(line) - 2 * n)):
        if line.find(line[i:i + n], i + n) >= 0:
            return line[i:i + n]
    return None


def message_quality(err):
    """Defects of an otherwise naming message: a bogus position, the same text twice, many lines
    of the same error."""
    line = next((l.strip() for l in (err or "").splitlines() if l.strip()), "")
    m = re.search(r"field `[^`]*\.(json|toml)`", line)
    if m:
        return f"names a file as the config field ({m.group(0)}): {line[:160]}"
    if "line 0," in line or "line 0:" in line:
        return f"misleading position in message: {line[:160]}"
    rep = repeated_chunk(line)
    if rep:
        return f"message repeats itself ({rep.strip()!r}...): {line[:160]}"
    errs = [l for l in err.splitlines() if l.lower().startswith("error")]
    if len(errs) > 1 and len(set(errs)) < len(errs):
        return f"error printed {len(errs)} times"
    return None


def ok_verdict(r, check=None, ctx=None, refuse=WEAK):
    c = crash_verdict(r)
    if c:
        return c
    if r.rc != 0:
        return refuse, f"valid input refused (exit {r.rc}): {first_line(r.err)}"
    if check:
        v = check(ctx, r)
        if v:
            return v
    return GOOD, ""


def any_verdict(r, must, check=None, ctx=None):
    """Either accepted (exit 0, then `check`) or refused with exit 2 and a naming message."""
    c = crash_verdict(r)
    if c:
        return c
    if r.rc == 0:
        if check:
            v = check(ctx, r)
            if v:
                return v
        return GOOD, "accepted"
    return error_verdict(r, must)


# --------------------------------------------------------------------------------------------
# cases


class Case:
    def __init__(self, group, name, cmd=None, setup=None, expect="err", must=None, check=None,
                 custom=None, timeout=None, silent_limit=None, progress_grace=None):
        self.group, self.name, self.cmd, self.setup = group, name, cmd, setup
        self.expect, self.must, self.check, self.custom = expect, must or [], check, custom
        self.timeout, self.silent_limit, self.progress_grace = timeout, silent_limit, progress_grace


class Ctx:
    """Per-case context: d = the case's temp directory, base = shared base datasets."""

    def __init__(self, runner, d, base):
        self.runner, self.d, self.base = runner, d, base
        self.cmds = []  # every command run (for the report)

    def p(self, *parts):
        return os.path.join(self.d, *parts)

    def run(self, cmd, **kw):
        r = self.runner.run(cmd, self.d, **kw)
        self.cmds.append(r)
        return r

    def write(self, name, data, mode="w"):
        path = self.p(name)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        if isinstance(data, (bytes, bytearray)):
            with open(path, "wb") as f:
                f.write(data)
        else:
            with open(path, "w", newline="") as f:
                f.write(data)
        return path

    def copy_base(self, key, dst):
        shutil.copytree(self.base[key], self.p(dst))
        return dst


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def rehash_manifest(dirpath):
    """Recompute sizes and hashes in manifest.json after a deliberate edit (so the reader gets
    past the integrity check and has to parse the edited file)."""
    mp = os.path.join(dirpath, "manifest.json")
    man = json.load(open(mp))
    for f in man["files"]:
        fp = os.path.join(dirpath, f["name"])
        f["bytes"] = os.path.getsize(fp)
        f["sha256"] = sha256(fp)
    json.dump(man, open(mp, "w"), indent=2)


def leaked_temps(dirpath):
    return sorted(os.path.basename(p) for p in glob.glob(os.path.join(dirpath, TEMP_GLOB))) + \
        sorted(os.path.basename(p) for p in glob.glob(os.path.join(dirpath, "*.tmp-*")))


# ---- NPY writer (NPY 1.0 by hand)


def npy_bytes(rows, descr="<f8", fortran=False, shape=None, truncate=None):
    if shape is None:
        shape = (len(rows), len(rows[0]) if rows else 0)
    hdr = "{'descr': '%s', 'fortran_order': %s, 'shape': %s, }" % (
        descr, "True" if fortran else "False",
        "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")")
    pad = 64 - (10 + len(hdr) + 1) % 64
    hdr = hdr + " " * pad + "\n"
    head = b"\x93NUMPY\x01\x00" + struct.pack("<H", len(hdr)) + hdr.encode("latin1")
    flat = []
    if fortran:
        for j in range(len(rows[0])):
            flat.extend(row[j] for row in rows)
    else:
        for row in rows:
            flat.extend(row)
    code = {"<f8": "<%dd", "<f4": "<%df", "<i8": "<%dq", "<i4": "<%di", ">f8": ">%dd"}[descr]
    body = struct.pack(code % len(flat), *([int(x) for x in flat] if "i" in descr else flat))
    data = head + body
    if truncate is not None:
        data = data[:truncate]
    return data


# ---- CSV helpers


def base_csv(ctx):
    return open(os.path.join(ctx.base["ds"], "trajectories.csv")).read()


def csv_rows(ctx):
    lines = base_csv(ctx).splitlines()
    return lines[0].split(","), [l.split(",") for l in lines[1:]]


def join_csv(header, rows, eol="\n"):
    return eol.join([",".join(header)] + [",".join(r) for r in rows]) + eol


def numeric_rows(ctx):
    h, rows = csv_rows(ctx)
    return h, [[float(x) for x in r] for r in rows]


def columns_json(ctx):
    return open(os.path.join(ctx.base["ds"], "trajectories.columns.json")).read()


# ---- masks


def base_masks(ctx):
    return json.load(open(os.path.join(ctx.base["ds"], "masks.json")))


def chain_masks(d, m=1):
    g = [[1 if (i == j or j == i - 1) else 0 for j in range(d)] for i in range(d)]
    return {"g_to_g": g, "a_to_g": [[1 if i == 0 else 0] * m for i in range(d)],
            "r_to_g": [0] * d, "g_to_r": [1 if i == d - 1 else 0 for i in range(d)],
            "a_to_r": [0] * m, "g_to_o": [1] * d}


def mask_variants():
    """(name, kind, transform(masks dict, ctx) -> bytes); kind 'err' or 'ok'."""
    def js(o):
        return json.dumps(o).encode()

    def unknown(m):
        m = dict(m); m["polcy"] = [[0] * len(m["g_to_g"])] * len(m["a_to_r"]); return js(m)

    def wrong_type_block(m):
        m = dict(m); m["g_to_g"] = "abc"; return js(m)

    def string_entries(m):
        m = dict(m); m["g_to_r"] = [str(x) for x in m["g_to_r"]]; return js(m)

    def wrong_dims(m):
        m = dict(m); m["g_to_g"] = m["g_to_g"][:-1]; return js(m)

    def ragged(m):
        m = dict(m); g = [list(r) for r in m["g_to_g"]]; g[2] = g[2][:-1]; m["g_to_g"] = g
        return js(m)

    def wrong_dims_vec(m):
        m = dict(m); m["a_to_r"] = m["a_to_r"] + [0, 0]; return js(m)

    def entry2(m):
        m = dict(m); g = [list(r) for r in m["g_to_g"]]; g[0][0] = 2; m["g_to_g"] = g; return js(m)

    def entry_neg(m):
        m = dict(m); r = list(m["g_to_r"]); r[0] = -1; m["g_to_r"] = r; return js(m)

    def entry_float(m):
        m = dict(m); r = list(m["g_to_r"]); r[0] = 0.5; m["g_to_r"] = r; return js(m)

    def entry_bool(m):
        m = dict(m); r = list(m["g_to_r"]); r[0] = True; m["g_to_r"] = r; return js(m)

    def missing_key(m):
        m = dict(m); del m["g_to_r"]; return js(m)

    def policy_dims(m):
        m = dict(m); m["policy"] = [[0, 1]]; return js(m)

    return [
        ("unknown_key_polcy", "err", unknown, ["polcy"]),
        ("wrong_type_block", "err", wrong_type_block, ["g_to_g"]),
        ("string_entries", "err", string_entries, ["g_to_r"]),
        ("bool_entry", "err", entry_bool, ["g_to_r"]),
        ("wrong_dims_rows", "err", wrong_dims, ["g_to_g"]),
        ("ragged_rows", "err", ragged, ["g_to_g"]),
        ("wrong_dims_a_to_r", "err", wrong_dims_vec, ["a_to_r"]),
        ("policy_wrong_dims", "err", policy_dims, ["policy"]),
        ("entry_2", "err", entry2, ["g_to_g"]),
        ("entry_negative", "err", entry_neg, ["g_to_r"]),
        ("entry_0.5", "err", entry_float, ["g_to_r"]),
        ("missing_g_to_r", "err", missing_key, ["g_to_r"]),
        ("empty_file", "err", lambda m: b"", [("empty", "eof", "end of")]),
        ("whitespace_only", "err", lambda m: b"  \n\n", [("empty", "eof", "end of")]),
        ("null", "err", lambda m: b"null", [("null", "expected", "invalid")]),
        ("top_level_array", "err", lambda m: b"[]", [("expected", "invalid", "array", "sequence")]),
        ("truncated_json", "err", lambda m: js(m)[: len(js(m)) // 2],
         [("eof", "end of", "truncated", "line")]),
        ("trailing_garbage", "err", lambda m: js(m) + b" }", [("trailing", "line")]),
        ("d_zero", "err", lambda m: js({"g_to_g": [], "a_to_g": [], "r_to_g": [], "g_to_r": [],
                                          "a_to_r": [0], "g_to_o": []}), [("d", "empty", "zero", "latent")]),
        ("bom", "ok", lambda m: b"\xef\xbb\xbf" + js(m), []),
        ("crlf_pretty", "ok", lambda m: json.dumps(m, indent=2).replace("\n", "\r\n").encode(), []),
    ]


def huge_masks_bytes(d):
    # d x d zero matrix written row by row (about 2 d^2 bytes) plus a diagonal
    rows = []
    z = ["0"] * d
    for i in range(d):
        z[i] = "1"
        rows.append("[" + ",".join(z) + "]")
        z[i] = "0"
    g = "[" + ",".join(rows) + "]"
    col = "[" + ",".join(["[0]"] * d) + "]"
    vec = "[" + ",".join(["0"] * d) + "]"
    ones = "[" + ",".join(["1"] * d) + "]"
    return ('{"g_to_g":%s,"a_to_g":%s,"r_to_g":%s,"g_to_r":%s,"a_to_r":[0],"g_to_o":%s}'
            % (g, col, vec, ones, ones)).encode()


def masks_cases():
    cases = []
    routes = {
        "truth": lambda f: ["adacred", "truth", "--masks", f],
        "dsep": lambda f: ["adacred", "dsep", "--masks", f, "--horizon", "3", "--x", "g0@1",
                           "--y", "r@2"],
        "generate": lambda f: ["adacred", "generate", "--masks", f, "--episodes", "5",
                               "--horizon", "10", "--seed", "1", "--out", "gen_out"],
    }
    for vname, kind, tf, must in mask_variants():
        for route, mk in routes.items():
            def setup(ctx, tf=tf):
                ctx.write("masks_x.json", tf(base_masks(ctx)))
            check = None
            if route == "generate":
                def check(ctx, r):
                    if not os.path.exists(ctx.p("gen_out", "manifest.json")):
                        return BAD, "exit 0 but no dataset written"
            cases.append(Case("masks", f"{route}:{vname}", mk("masks_x.json"), setup=setup,
                              expect=kind, must=["masks_x.json"] + must, check=check))

        # inside a dataset directory read by recover (manifest re-hashed so the parser is reached)
        def setup_ds(ctx, tf=tf):
            ctx.copy_base("ds", "ds")
            ctx.write("ds/masks.json", tf(base_masks(ctx)))
            rehash_manifest(ctx.p("ds"))
        cases.append(Case("masks", f"recover-dir:{vname}", ["adacred", "recover", "--data", "ds"],
                          setup=setup_ds, expect=kind, must=["masks.json"] + must))

    # huge dims
    for route in ("truth", "generate"):
        def setup_h(ctx):
            ctx.write("huge.json", huge_masks_bytes(3000))
        cases.append(Case("masks", f"{route}:huge_dims_d3000", routes[route]("huge.json"),
                          setup=setup_h, expect="any", must=[("huge.json", "3000")], timeout=60,
                          silent_limit=15, progress_grace=10))

    def setup_hd(ctx):
        ctx.copy_base("ds", "ds")
        ctx.write("ds/masks.json", huge_masks_bytes(3000))
        rehash_manifest(ctx.p("ds"))
    cases.append(Case("masks", "recover-dir:huge_dims_d3000", ["adacred", "recover", "--data", "ds"],
                      setup=setup_hd, expect="err", must=["masks.json", ("3000", "dim", "d =")]))
    cases.append(Case("masks", "truth:missing_file", ["adacred", "truth", "--masks", "nope.json"],
                      must=["nope.json", ("no such", "not found", "missing")]))
    cases.append(Case("masks", "truth:directory", ["adacred", "truth", "--masks", "."],
                      must=[("directory", "is a dir")]))
    return cases


# ---- trajectories


def traj_cases():
    cases = []

    def csv_case(name, make, expect="err", must=(), check=None, cmd=None):
        def setup(ctx):
            ctx.write("t.csv", make(ctx))
        cases.append(Case("trajectories", "csv:" + name,
                          cmd or ["adacred", "recover", "--data", "t.csv"], setup=setup,
                          expect=expect, must=["t.csv"] + list(must), check=check))

    def edit_rows(fn):
        def make(ctx):
            h, rows = csv_rows(ctx)
            return fn(h, rows)
        return make

    csv_case("baseline", lambda c: base_csv(c), expect="ok")
    csv_case("wrong_header", edit_rows(lambda h, r: join_csv(["ep", "time"] + h[2:], r)),
             must=[("header", "column", "episode")])
    csv_case("missing_r", edit_rows(lambda h, r: join_csv(h[:-1], [x[:-1] for x in r])),
             must=[("r", "reward", "column")])
    csv_case("extra_column", edit_rows(lambda h, r: join_csv(h + ["extra"], [x + ["0"] for x in r])),
             expect="any", must=["extra"])
    csv_case("duplicate_column", edit_rows(lambda h, r: join_csv(h[:3] + ["g0"] + h[4:], r)),
             must=[("g0", "duplicate")])
    csv_case("columns_reordered", edit_rows(
        lambda h, r: join_csv(h[:2] + [h[3], h[2]] + h[4:], [x[:2] + [x[3], x[2]] + x[4:] for x in r])),
        expect="any", must=[("order", "column", "header")])

    def nonnum(h, r):
        r = [list(x) for x in r]; r[5][3] = "abc"; return join_csv(h, r)
    csv_case("non_numeric", edit_rows(nonnum), must=[("abc", "numeric", "number", "parse"), ("row", "line")])

    def empty_cell(h, r):
        r = [list(x) for x in r]; r[5][3] = ""; return join_csv(h, r)
    csv_case("empty_cell", edit_rows(empty_cell), must=[("row", "line")])

    def short_row(h, r):
        r = [list(x) for x in r]; r[7] = r[7][:-2]; return join_csv(h, r)
    csv_case("short_row", edit_rows(short_row), must=[("row", "line"), ("field", "column", "values")])

    for val in ("NaN", "nan", "inf", "-inf", "1e309"):
        def f(h, r, val=val):
            r = [list(x) for x in r]; r[4][4] = val; return join_csv(h, r)
        csv_case("value_" + val, edit_rows(f), must=[("row", "line"), ("nan", "inf", "finite", "overflow", "range")])

    def big(h, r):
        r = [list(x) for x in r]; r[4][4] = "1e308"; r[9][5] = "-1.7976931348623157e308"; return join_csv(h, r)
    csv_case("value_1e308", edit_rows(big), must=[("row", "line"), ("overflow", "finite", "large", "range")])

    def t_not_inc(h, r):
        r = [list(x) for x in r]; r[3][1], r[4][1] = r[4][1], r[3][1]; return join_csv(h, r)
    csv_case("t_not_increasing", edit_rows(t_not_inc), must=[("row", "line"), ("t", "time")])

    def t_gap(h, r):
        r = [list(x) for x in r]
        for x in r[3:30]:
            x[1] = str(int(x[1]) + 5)
        return join_csv(h, r)
    csv_case("t_gap", edit_rows(t_gap), expect="any", must=[("row", "line")])

    def t_float(h, r):
        r = [list(x) for x in r]; r[3][1] = "2.5"; return join_csv(h, r)
    csv_case("t_fractional", edit_rows(t_float), must=[("row", "line")])

    def noncontig(h, r):
        ep0 = [x for x in r if x[0] == "0"]; ep1 = [x for x in r if x[0] == "1"]
        rest = [x for x in r if x[0] not in ("0", "1")]
        return join_csv(h, ep0[:15] + ep1 + ep0[15:] + rest)
    csv_case("non_contiguous_episodes", edit_rows(noncontig), must=[("episode",), ("row", "line")])

    def neg_episode(h, r):
        r = [list(x) for x in r]
        for x in r:
            if x[0] == "0":
                x[0] = "-1"
        return join_csv(h, r)
    csv_case("negative_episode_id", edit_rows(neg_episode), expect="any", must=[("episode",)])

    csv_case("crlf", edit_rows(lambda h, r: join_csv(h, r, "\r\n")), expect="ok")
    csv_case("bom", lambda c: "\ufeff" + base_csv(c), expect="ok")
    csv_case("no_trailing_newline", lambda c: base_csv(c).rstrip("\n"), expect="ok")
    csv_case("blank_lines_at_end", lambda c: base_csv(c) + "\n\n", expect="any", must=[("line", "row")])
    csv_case("empty_file", lambda c: "", must=[("empty", "header")])
    csv_case("header_only", edit_rows(lambda h, r: ",".join(h) + "\n"), must=[("no rows", "empty", "rows", "no data")])
    csv_case("header_only_g_columns", lambda c: "episode,t,g0,g1\n0,0,1,2\n", must=[("r", "column", "reward")])
    csv_case("semicolon_delimited", edit_rows(lambda h, r: join_csv(h, r).replace(",", ";")),
             must=[("header", "column", "episode")])
    csv_case("binary_garbage", lambda c: "\x00\x01\x02garbage\xff", must=[])

    def one_ep(h, r):
        return join_csv(h, [x for x in r if x[0] == "0"])
    csv_case("one_episode", edit_rows(one_ep), expect="any", must=[("episode", "rows", "transitions", "few")])

    def two_rows(h, r):
        return join_csv(h, r[:2])
    csv_case("two_rows", edit_rows(two_rows), expect="any", must=[("rows", "transitions", "few", "sample")])

    # tiny-scale column: Fisher-z is scale invariant, the estimate must equal the unscaled one
    def tiny(h, r):
        r = [list(x) for x in r]
        for x in r:
            x[2] = repr(float(x[2]) * 1e-200)
        return join_csv(h, r)

    def tiny_check(ctx, res):
        low = (res.out + res.err).lower()
        for w in ("constant", "collinear", "singular", "degenerate"):
            if w in low:
                return BAD, f"tiny-scale column reported as {w}"
        ref = ctx.run(["adacred", "recover", "--data", "ref.csv", "--json"])
        try:
            a = json.loads(res.out)["masks"]
            b = json.loads(ref.out)["masks"]
        except Exception as e:  # noqa: BLE001
            return WEAK, f"cannot compare JSON estimates: {e}"
        if a != b:
            return BAD, "estimate changes when g0 is scaled by 1e-200 (Fisher-z is scale invariant)"

    def setup_tiny(ctx):
        ctx.write("t.csv", tiny(*csv_rows(ctx)))
        ctx.write("ref.csv", base_csv(ctx))
    def custom_tiny(ctx):
        setup_tiny(ctx)
        r = ctx.run(["adacred", "recover", "--data", "t.csv", "--json"])
        c = crash_verdict(r)
        if c:
            return c
        if r.rc != 0:
            low = r.err.lower()
            said = [w for w in ("constant", "collinear", "singular", "degenerate") if w in low]
            if said:
                return WEAK, f"refused as {said[0]} (misleading: only the scale changed): {first_line(r.err)}"
            return WEAK, f"valid input refused (exit {r.rc}): {first_line(r.err)}"
        return tiny_check(ctx, r) or (GOOD, "")
    cases.append(Case("trajectories", "csv:tiny_scale_g0_1e-200", custom=custom_tiny))

    def setup_huge_scale(ctx):
        h, r = csv_rows(ctx)
        r = [list(x) for x in r]
        for x in r:
            x[2] = repr(float(x[2]) * 1e150)
        ctx.write("t.csv", join_csv(h, r))
    cases.append(Case("trajectories", "csv:huge_scale_g0_1e150", ["adacred", "recover", "--data", "t.csv"],
                      setup=setup_huge_scale, expect="any", must=["t.csv", ("overflow", "large", "finite")]))

    def setup_const(ctx):
        h, r = csv_rows(ctx)
        r = [list(x) for x in r]
        for x in r:
            x[3] = "1.0"
        ctx.write("t.csv", join_csv(h, r))
    cases.append(Case("trajectories", "csv:constant_column", ["adacred", "recover", "--data", "t.csv"],
                      setup=setup_const, expect="any", must=["g1", ("constant", "variance")]))

    def setup_dup(ctx):
        h, r = csv_rows(ctx)
        r = [list(x) for x in r]
        for x in r:
            x[4] = x[3]
        ctx.write("t.csv", join_csv(h, r))
    cases.append(Case("trajectories", "csv:collinear_columns", ["adacred", "recover", "--data", "t.csv"],
                      setup=setup_dup, expect="any", must=[("collinear", "singular", "g1", "g2")]))

    # 10 episodes x 20 rows: must produce a report
    def setup_small(ctx):
        r = ctx.run(["adacred", "generate", "--seed", "1", "--episodes", "10", "--horizon", "20", "--out", "small"])
        if r.rc != 0:
            raise RuntimeError("generate failed: " + r.head())
    # recover works; learn-masks (which resamples whole episodes: 10 < d + 1) refuses naming the
    # flag that helps, and works with it; verify reports what it cannot compute and exits 1
    cases.append(Case("trajectories", "small_10x20:recover", ["adacred", "recover", "--data", "small"],
                      setup=setup_small, expect="ok"))
    for cmdname, cmd in (("learn-masks", ["adacred", "learn-masks", "--data", "small"]),
                         ("learn-masks-cv", ["adacred", "learn-masks", "--data", "small", "--select", "cv"])):
        cases.append(Case("trajectories", f"small_10x20:{cmdname}", cmd, setup=setup_small,
                          expect="err", must=["--folds"]))
    cases.append(Case("trajectories", "small_10x20:learn-masks-folds",
                      ["adacred", "learn-masks", "--data", "small", "--folds", "40"],
                      setup=setup_small, expect="ok"))

    cases.append(Case("trajectories", "small_10x20:verify",
                      ["adacred", "verify", "--data", "small", "--out", "rep"],
                      setup=setup_small, expect="verify"))

    # ci-test on CSV
    csv_case("ci_test_bad_var", lambda c: base_csv(c), must=["g99"],
             cmd=["adacred", "ci-test", "--data", "t.csv", "--x", "g99@-1", "--y", "g0@0"])
    cases[-1].must = ["g99"]
    csv_case("ci_test_bad_lag", lambda c: base_csv(c), must=[("@-5", "lag", "time")],
             cmd=["adacred", "ci-test", "--data", "t.csv", "--x", "g1@-5", "--y", "g0@0"])
    cases[-1].must = [("g1@-5", "lag", "time")]
    csv_case("ci_test_x_in_given", lambda c: base_csv(c), expect="any", must=[("g1@-1",)],
             cmd=["adacred", "ci-test", "--data", "t.csv", "--x", "g1@-1", "--y", "g0@0", "--given", "g1@-1"])
    cases[-1].must = ["g1@-1"]
    csv_case("ci_test_ok", lambda c: base_csv(c), expect="ok",
             cmd=["adacred", "ci-test", "--data", "t.csv", "--x", "g1@-1", "--y", "g0@0", "--given", "g0@-1"])

    # NPY
    def npy_case(name, make, expect="err", must=(), with_columns=True, check=None):
        def setup(ctx):
            ctx.write("t.npy", make(ctx))
            if with_columns:
                ctx.write("t.columns.json", columns_json(ctx))
        cases.append(Case("trajectories", "npy:" + name, ["adacred", "recover", "--data", "t.npy"],
                          setup=setup, expect=expect, must=["t.npy"] + list(must), check=check))

    def rows_of(ctx):
        return numeric_rows(ctx)[1]
    npy_case("baseline", lambda c: npy_bytes(rows_of(c)), expect="ok")
    npy_case("baseline_from_generate", lambda c: open(os.path.join(c.base["ds"], "trajectories.npy"), "rb").read(),
             expect="ok")
    npy_case("no_columns_json", lambda c: npy_bytes(rows_of(c)), with_columns=False,
             must=[("columns",)])
    cases[-1].must = ["t.columns.json"]
    npy_case("truncated_data", lambda c: npy_bytes(rows_of(c))[:-1000], must=[("truncated", "short", "size", "bytes")])
    npy_case("truncated_header", lambda c: npy_bytes(rows_of(c))[:40], must=[("truncated", "header", "short")])
    npy_case("empty_file", lambda c: b"", must=[("empty", "truncated", "magic", "header")])
    npy_case("bad_magic", lambda c: b"NOTNUMPY" + npy_bytes(rows_of(c))[8:], must=[("magic", "npy", "header")])
    npy_case("dtype_f4", lambda c: npy_bytes(rows_of(c), descr="<f4"), expect="any", must=[("dtype", "<f4", "f4", "float32")])
    npy_case("dtype_i8", lambda c: npy_bytes([[int(v) for v in r] for r in rows_of(c)], descr="<i8"),
             expect="any", must=[("dtype", "<i8", "i8", "int")])
    npy_case("dtype_big_endian", lambda c: npy_bytes(rows_of(c), descr=">f8"), expect="any",
             must=[("dtype", ">f8", "endian")])
    npy_case("fortran_order", lambda c: npy_bytes(rows_of(c), fortran=True), expect="any",
             must=[("fortran",)])
    npy_case("shape_3d", lambda c: npy_bytes(rows_of(c), shape=(20, 30, 15)), must=[("shape", "2-d", "2d", "dimension")])
    npy_case("shape_1d", lambda c: npy_bytes(rows_of(c), shape=(600 * 15,)), must=[("shape", "2-d", "2d", "dimension")])
    npy_case("shape_mismatch_columns", lambda c: npy_bytes([r[:-1] for r in rows_of(c)]),
             must=[("column", "15", "14")])

    def npy_nan(c):
        r = [list(x) for x in rows_of(c)]; r[3][4] = float("nan"); return npy_bytes(r)
    npy_case("nan_value", npy_nan, must=[("nan", "finite"), ("row", "line")])

    def npy_huge(c):
        r = [list(x) for x in rows_of(c)]; r[3][4] = 1.7976931348623157e308; return npy_bytes(r)
    npy_case("value_1.8e308", npy_huge, must=[("overflow", "finite", "large", "range"), ("row", "line")])

    def npy_hdr_lies(c):
        b = npy_bytes(rows_of(c), shape=(60000, 15))
        return b[:len(npy_bytes([[0.0] * 15], shape=(60000, 15))) - 15 * 8] + npy_bytes(rows_of(c))[128:]
    npy_case("shape_claims_more_rows", npy_hdr_lies, must=[("truncated", "short", "size", "bytes")])

    def npy_huge_shape(c):
        return npy_bytes(rows_of(c), shape=(10 ** 15, 15))[:200]
    npy_case("shape_1e15_rows", npy_huge_shape, must=[("truncated", "short", "size", "bytes", "large")])

    def setup_cols_bad(ctx):
        ctx.write("t.npy", npy_bytes(rows_of(ctx)))
        ctx.write("t.columns.json", '["episode","t","g0"')
    cases.append(Case("trajectories", "npy:columns_json_truncated", ["adacred", "recover", "--data", "t.npy"],
                      setup=setup_cols_bad, must=["t.columns.json"]))

    # data dir edge cases
    cases.append(Case("trajectories", "data:missing_path", ["adacred", "recover", "--data", "nope"],
                      must=["nope", ("no such", "not found", "does not exist", "missing")]))
    cases.append(Case("trajectories", "data:empty_dir", ["adacred", "recover", "--data", "e"],
                      setup=lambda c: os.makedirs(c.p("e")), must=["e", ("empty", "not a dataset", "neither")]))
    cases.append(Case("trajectories", "data:unknown_extension", ["adacred", "recover", "--data", "t.txt"],
                      setup=lambda c: c.write("t.txt", base_csv(c)), expect="any", must=["t.txt"]))
    return cases


# ---- configs

GEN_TOML_OK = "seed = 3\n\n[episodes]\nn_episodes = 20\nhorizon = 30\n"


def gen_config_variants():
    """(name, json text or None, toml text or None, must (besides the file name), expect)."""
    ep = {"n_episodes": 20, "horizon": 30}

    def js(o):
        return json.dumps(o, indent=2) + "\n"
    return [
        ("ok", js({"seed": 3, "episodes": ep}), GEN_TOML_OK, [], "ok"),
        ("bom", "\ufeff" + js({"seed": 3, "episodes": ep}), "\ufeff" + GEN_TOML_OK, [], "ok"),
        ("unknown_top_key", js({"sead": 3, "episodes": ep}), "sead = 3\n[episodes]\nn_episodes = 20\nhorizon = 30\n",
         ["sead"], "err"),
        ("unknown_nested_key", js({"episodes": {"n_episodes": 20, "horizn": 30}}),
         "[episodes]\nn_episodes = 20\nhorizn = 30\n", ["horizn"], "err"),
        ("wrong_type_seed", js({"seed": "abc", "episodes": ep}), 'seed = "abc"\n[episodes]\nn_episodes = 20\nhorizon = 30\n',
         ["seed"], "err"),
        ("negative_seed", js({"seed": -1, "episodes": ep}), "seed = -1\n[episodes]\nn_episodes = 20\nhorizon = 30\n",
         ["seed"], "err"),
        ("horizon_1", js({"episodes": {"n_episodes": 20, "horizon": 1}}), "[episodes]\nn_episodes = 20\nhorizon = 1\n",
         ["episodes.horizon"], "err"),
        ("episodes_0", js({"episodes": {"n_episodes": 0, "horizon": 30}}), "[episodes]\nn_episodes = 0\nhorizon = 30\n",
         ["n_episodes"], "err"),
        ("density_1.5", js({"structure": {"kind": "sampled", "density_gg": 1.5}, "episodes": ep}),
         '[structure]\nkind = "sampled"\ndensity_gg = 1.5\n[episodes]\nn_episodes = 20\nhorizon = 30\n',
         ["density_gg"], "err"),
        ("d_0", js({"structure": {"kind": "sampled", "d": 0}, "episodes": ep}),
         '[structure]\nkind = "sampled"\nd = 0\n[episodes]\nn_episodes = 20\nhorizon = 30\n', ["structure.d"], "err"),
        ("d_huge", js({"structure": {"kind": "sampled", "d": 10 ** 9}, "episodes": ep}),
         '[structure]\nkind = "sampled"\nd = 1000000000\n[episodes]\nn_episodes = 20\nhorizon = 30\n',
         [("structure.d", "d =")], "err"),
        ("negative_noise_scale", js({"noise": {"family": "gaussian", "latent_scale": -1.0}, "episodes": ep}),
         '[noise]\nfamily = "gaussian"\nlatent_scale = -1.0\n[episodes]\nn_episodes = 20\nhorizon = 30\n',
         ["latent_scale"], "err"),
        ("nan_noise_scale", js({"noise": {"family": "gaussian", "latent_scale": 1e999}, "episodes": ep}),
         '[noise]\nfamily = "gaussian"\nlatent_scale = nan\n[episodes]\nn_episodes = 20\nhorizon = 30\n',
         [("latent_scale", "line")], "err"),
        ("inf_weight_range", None,
         '[mechanism]\nkind = "linear"\nweight_range = [0.5, inf]\n[episodes]\nn_episodes = 20\nhorizon = 30\n',
         ["weight_range"], "err"),
        ("reversed_weight_range", js({"mechanism": {"kind": "linear", "weight_range": [1.0, 0.5]}, "episodes": ep}),
         '[mechanism]\nkind = "linear"\nweight_range = [1.0, 0.5]\n[episodes]\nn_episodes = 20\nhorizon = 30\n',
         ["weight_range"], "err"),
        ("unstable_spectral_radius_3", js({"mechanism": {"kind": "linear", "spectral_radius": 3.0},
                                            "episodes": {"n_episodes": 20, "horizon": 800}}),
         '[mechanism]\nkind = "linear"\nspectral_radius = 3.0\n[episodes]\nn_episodes = 20\nhorizon = 800\n',
         ["spectral_radius"], "err"),
        ("discrete_m2", js({"structure": {"kind": "sampled", "m": 2}, "actions": {"discrete": {"levels": 3}}, "episodes": ep}),
         '[structure]\nkind = "sampled"\nm = 2\n[actions.discrete]\nlevels = 3\n[episodes]\nn_episodes = 20\nhorizon = 30\n',
         [("discrete", "m = 1", "structure.m")], "err"),
        ("discrete_levels_1", js({"structure": {"kind": "sampled", "m": 1}, "actions": {"discrete": {"levels": 1}}, "episodes": ep}),
         '[structure]\nkind = "sampled"\nm = 1\n[actions.discrete]\nlevels = 1\n[episodes]\nn_episodes = 20\nhorizon = 30\n',
         ["levels"], "err"),
        ("syntax_error_line4", '{\n  "seed": 3,\n  "episodes": {\n    "n_episodes": 20,,\n    "horizon": 30}\n}\n',
         'seed = 3\n[episodes]\nn_episodes = 20\nhorizon = = 30\n',
         [("line 4", ":4:", "line: 4")], "err"),
        ("empty_file", "", "", [], "any"),
        ("truncated", js({"seed": 3, "episodes": ep})[:25], "seed = 3\n[episodes\n", [("line", "eof", "end of")], "err"),
        ("wrong_format_toml_in_json", GEN_TOML_OK, None, [("line", "expected")], "err"),
        ("bad_enum_mechanism", js({"mechanism": {"kind": "quantum"}, "episodes": ep}),
         '[mechanism]\nkind = "quantum"\n[episodes]\nn_episodes = 20\nhorizon = 30\n', ["quantum"], "err"),
    ]


def config_cases():
    cases = []
    for name, jtext, ttext, must, expect in gen_config_variants():
        for ext, text in (("json", jtext), ("toml", ttext)):
            if text is None:
                continue
            fname = f"cfg.{ext}"

            def setup(ctx, text=text, fname=fname):
                ctx.write(fname, text)

            def gen_check(ctx, r):
                if not os.path.exists(ctx.p("out", "manifest.json")):
                    return BAD, "exit 0 but no dataset"
                if name.startswith("unstable"):
                    return data_finite_check(ctx.p("out"))
            exp = expect
            if name == "empty_file" and ext == "json":
                exp = "err"
            cases.append(Case("configs", f"generate:{ext}:{name}",
                              ["adacred", "generate", "--config", fname, "--out", "out"], setup=setup,
                              expect=exp, must=[fname] + must, check=gen_check))
            if name in ("ok", "bom"):
                vexp = "verify"  # checks may legitimately fail on 600 rows: exit 0 or 1
            else:
                vexp = exp
            cases.append(Case("configs", f"verify:{ext}:{name}",
                              ["adacred", "verify", "--config", fname, "--out", "rep"], setup=setup,
                              expect=vexp, must=[fname] + must, check=verify_check))
    # flags
    flag_cases = [
        ("discrete_flag_m2", ["--discrete", "3", "--m", "2"], [("--discrete", "discrete"), ("m = 1", "--m")]),
        ("d_0", ["--d", "0"], [("--d", "structure.d")]),
        ("episodes_0", ["--episodes", "0"], [("--episodes", "n_episodes")]),
        ("horizon_1", ["--horizon", "1"], [("--horizon", "horizon")]),
        ("noise_scale_neg", ["--noise-scale=-1"], [("noise-scale", "latent_scale")]),
        ("noise_scale_nan", ["--noise-scale", "nan"], [("noise-scale", "latent_scale")]),
        ("density_2", ["--density-gg", "2"], [("density-gg", "density_gg")]),
        ("policy_edges_without_feedback", ["--policy-edges", "3"], [("policy", "linear-feedback")]),
        ("reward_parents_gt_d", ["--d", "5", "--reward-parents", "10"], [("reward-parents", "reward_parents")]),
        ("distractors_gt_d", ["--d", "3", "--distractors", "10"], [("distractors",)]),
        ("dof_0", ["--noise", "student-t", "--dof", "0"], [("dof",)]),
        ("patch_dim_0", ["--observation", "patches", "--patch-dim", "0"], [("patch-dim", "patch_dim")]),
        ("bad_enum", ["--mechanism", "quantum"], [("quantum",)]),
        ("config_missing", ["--config", "nope.json"], [("nope.json",)]),
    ]
    for name, flags, must in flag_cases:
        cases.append(Case("configs", "generate-flags:" + name,
                          ["adacred", "generate", "--episodes", "5", "--horizon", "10", "--out", "out"] + flags
                          if "--episodes" not in flags and "--horizon" not in flags else
                          ["adacred", "generate", "--out", "out"] + flags,
                          must=must))
    cases.extend(run_config_cases())
    cases.extend(flag_misc_cases())
    return cases


def data_finite_check(d):
    try:
        txt = open(os.path.join(d, "trajectories.csv")).read()
    except OSError as e:
        return WEAK, f"cannot read output: {e}"
    low = txt.lower()
    if "nan" in low or "inf" in low:
        return BAD, "exit 0 and the dataset holds NaN/inf (unstable dynamics not refused)"
    mx = 0.0
    for line in txt.splitlines()[1:]:
        for v in line.split(",")[2:]:
            try:
                mx = max(mx, abs(float(v)))
            except ValueError:
                pass
    if mx > 1e12:
        return BAD, f"exit 0 with exploding values (max |x| = {mx:.3g}); unstable dynamics not refused"
    return WEAK, f"accepted spectral_radius 3 without a message (max |x| = {mx:.3g})"


def verify_check(ctx, r):
    if not os.path.exists(ctx.p("rep", "report.json")):
        return WEAK, "exit 0 but no report.json"


TINY_RUN = {"model": {"spatial_dim": 8, "temporal_dim": 8, "spatial_heads": 1, "temporal_heads": 1,
                      "layers": 1, "mlp_ratio": 1, "context_len": 4},
            "train": {"stage1_steps": 10, "stage2_steps": 10, "batch_size": 4, "warmup_steps": 2,
                      "checkpoint_every": 5, "log_every": 5, "progress": False}}


def deep_merge(a, b):
    out = json.loads(json.dumps(a))
    for k, v in b.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def run_config_cases():
    cases = []
    variants = [
        ("ok", {}, [], "ok"),
        ("unknown_model_key_layerz", {"model": {"layerz": 2}}, ["layerz"], "err"),
        ("unknown_top_key_trian", {"trian": {"seed": 1}}, ["trian"], "err"),
        ("spatial_dim_1e8", {"model": {"spatial_dim": 100000000}}, ["spatial_dim"], "err"),
        ("temporal_dim_1e8", {"model": {"temporal_dim": 100000000}}, ["temporal_dim"], "err"),
        ("layers_1e6", {"model": {"layers": 1000000}}, ["layers"], "err"),
        ("mlp_ratio_1e7", {"model": {"mlp_ratio": 10000000}}, ["mlp_ratio"], "err"),
        ("context_len_1e8", {"model": {"context_len": 100000000}}, ["context_len"], "err"),
        ("batch_size_1e8", {"train": {"batch_size": 100000000}}, ["batch_size"], "err"),
        ("spatial_dim_0", {"model": {"spatial_dim": 0}}, ["spatial_dim"], "err"),
        ("spatial_heads_0", {"model": {"spatial_heads": 0}}, ["spatial_heads"], "err"),
        ("heads_not_dividing", {"model": {"spatial_dim": 8, "spatial_heads": 3}}, ["spatial"], "err"),
        ("layers_0", {"model": {"layers": 0}}, ["layers"], "err"),
        ("context_len_0", {"model": {"context_len": 0}}, ["context_len"], "err"),
        ("batch_size_0", {"train": {"batch_size": 0}}, ["batch_size"], "err"),
        ("negative_layers", {"model": {"layers": -1}}, ["layers"], "err"),
        ("negative_lr", {"train": {"optim": {"lr": -0.1}}}, ["lr"], "err"),
        ("lr_huge_1e308", {"train": {"optim": {"lr": 1e308}}}, ["lr"], "any"),
        ("dropout_1.5", {"model": {"dropout": 1.5}}, ["dropout"], "err"),
        ("keep_rate_2", {"model": {"credit": {"spatial_keep": 2.0}}}, ["spatial_keep"], "err"),
        ("checkpoint_every_0", {"train": {"checkpoint_every": 0}}, ["checkpoint_every"], "any"),
        ("zero_steps", {"train": {"stage1_steps": 0, "stage2_steps": 0}}, [("steps",)], "any"),
        ("bad_device", {"train": {"device": "tpu"}}, ["tpu"], "err"),
        ("wrong_type", {"model": {"layers": "two"}}, ["layers"], "err"),
        ("reward_heads_ok", {"model": {"credit": {"reward_horizons": 3}}}, [], "ok"),
        ("reward_horizons_1e6", {"model": {"credit": {"reward_horizons": 1000000}}}, ["reward_horizons"], "err"),
        ("reward_weight_negative", {"model": {"credit": {"reward_horizons": 3, "reward_weight": -1.0}}},
         ["reward_weight"], "err"),
        ("action_off_without_heads", {"model": {"credit": {"action_trains_credit": False}}},
         ["action_trains_credit"], "err"),
        ("keep_at_most_ok", {"model": {"credit": {"keep_rule": "at_most", "keep_penalty": 0.05}}},
         [], "ok"),
        ("keep_rule_unknown", {"model": {"credit": {"keep_rule": "at_least"}}}, ["keep_rule"], "err"),
        ("keep_penalty_negative", {"model": {"credit": {"keep_penalty": -0.5}}}, ["keep_penalty"], "err"),
        ("keep_penalty_1e9", {"model": {"credit": {"keep_penalty": 1e9}}}, ["keep_penalty"], "err"),
    ]
    for name, patch, must, expect in variants:
        def setup(ctx, patch=patch):
            ctx.copy_base("pds", "pds")
            ctx.write("model.json", json.dumps(deep_merge(TINY_RUN, patch), indent=2))

        def check(ctx, r):
            if not os.path.exists(ctx.p("run", "summary.json")):
                return WEAK, "exit 0 but no summary.json"
        cases.append(Case("configs", "train-config:" + name,
                          ["adacred", "train", "--data", "pds", "--config", "model.json", "--out", "run"],
                          setup=setup, expect=expect, must=["model.json"] + must, check=check,
                          timeout=20 if name.endswith(("1e8", "1e6", "1e7")) else None))

    def preset_setup(ctx):
        ctx.copy_base("pds", "pds")
        ctx.write("model.json", json.dumps(TINY_RUN, indent=2))
    cases.append(Case("configs", "train:preset_with_config",
                      ["adacred", "train", "--data", "pds", "--preset", "credit", "--config", "model.json",
                       "--out", "run"],
                      setup=preset_setup, expect="err", must=["--preset", "--config"]))
    cases.append(Case("configs", "train:unknown_preset",
                      ["adacred", "train", "--data", "pds", "--preset", "credt", "--out", "run"],
                      setup=preset_setup, expect="err", must=["credt", "credit"]))

    for name, text, must in (("syntax_error", '{\n "model": {\n  "layers": 2,,\n }\n}\n', [("line 3", ":3:", "line: 3")]),
                             ("empty_file", "", [("empty", "eof", "end of")]),
                             ("bom", "\ufeff" + json.dumps(TINY_RUN), None)):
        def setup(ctx, text=text):
            ctx.copy_base("pds", "pds")
            ctx.write("model.json", text)
        cases.append(Case("configs", "train-config:" + name,
                          ["adacred", "train", "--data", "pds", "--config", "model.json", "--out", "run"],
                          setup=setup, expect="ok" if must is None else "err", must=["model.json"] + (must or [])))

    def setup_id(ctx):
        ctx.copy_base("ds", "ds")
        ctx.write("model.json", json.dumps(TINY_RUN))
    cases.append(Case("configs", "train:identity_observation_dataset",
                      ["adacred", "train", "--data", "ds", "--config", "model.json", "--out", "run"],
                      setup=setup_id, must=[("patches", "observation")]))

    def setup_hold(ctx):
        ctx.copy_base("pds", "pds")
        ctx.write("model.json", json.dumps(TINY_RUN))
    for hv in ("1.0", "-0.1", "nan"):
        cases.append(Case("configs", f"train:holdout_{hv}",
                          ["adacred", "train", "--data", "pds", "--config", "model.json", "--out", "run",
                           f"--holdout={hv}"], setup=setup_hold, must=["holdout"]))
    return cases


def flag_misc_cases():
    cases = []

    def ds(ctx):
        ctx.copy_base("ds", "ds")
    for name, args, must in [
        ("alpha_2", ["--alpha", "2"], ["alpha"]),
        ("alpha_0", ["--alpha", "0"], ["alpha"]),
        ("alpha_nan", ["--alpha", "nan"], ["alpha"]),
        ("alpha_negative", ["--alpha=-0.5"], ["alpha"]),
        ("bad_test", ["--test", "bogus"], ["bogus"]),
        ("bad_correction", ["--correction", "bogus"], ["bogus"]),
        ("bad_conditioning", ["--conditioning", "bogus"], ["bogus"]),
        ("preselect_2", ["--preselect", "2"], ["preselect"]),
    ]:
        cases.append(Case("configs", "recover-flags:" + name, ["adacred", "recover", "--data", "ds"] + args,
                          setup=ds, must=must))
    for name, args, must in [
        ("gamma_nan", ["--gamma", "nan"], ["gamma"]),
        ("gamma_2", ["--gamma", "2"], ["gamma"]),
        ("bad_method", ["--method", "bogus"], ["bogus"]),
        ("confirm_alpha_5", ["--confirm-alpha", "5"], ["confirm-alpha"]),
    ]:
        cases.append(Case("configs", "learn-masks-flags:" + name, ["adacred", "learn-masks", "--data", "ds"] + args,
                          setup=ds, must=must))
    cases.append(Case("configs", "eval:not_a_run_dir", ["adacred", "eval", "--run", "ds"], setup=ds,
                      must=["ds", ("run", "checkpoint", "model")]))
    cases.append(Case("configs", "credit:not_a_run_dir", ["adacred", "credit", "--run", "ds"], setup=ds,
                      must=["ds", ("run", "checkpoint", "model")]))
    cases.append(Case("configs", "eval:missing_run", ["adacred", "eval", "--run", "nope"],
                      must=["nope"]))
    cases.append(Case("configs", "errata:json", ["adacred", "errata", "--json"], expect="ok",
                      check=lambda c, r: None if json.loads(r.out) else (WEAK, "empty errata")))
    cases.append(Case("configs", "truth:horizon_0", ["adacred", "truth", "--masks", "ds/masks.json", "--horizon", "0"],
                      setup=ds, expect="any", must=["horizon"]))
    cases.append(Case("configs", "truth:horizon_1e9", ["adacred", "truth", "--masks", "ds/masks.json", "--horizon", "1000000000"],
                      setup=ds, expect="any", must=["horizon"], silent_limit=15, progress_grace=10))
    return cases


# ---- own data (--schema / column flags), exports and score


def own_data_cases():
    cases = []
    own = "x,y,z,note\n1,2,3,a\n2,3,4,b\n3,4,5,c\n4,5,6,d\n5,6,7,e\n6,7,8,f\n"

    def write_own(ctx, text=own):
        ctx.write("own.csv", text)

    def with_schema(obj, text=own):
        def setup(ctx):
            write_own(ctx, text)
            ctx.write("schema.json", obj if isinstance(obj, str) else json.dumps(obj))
        return setup

    for name, schema, must in [
        ("missing_column", {"g": ["x", "w"], "r": "z"}, ["`w`", "schema.json"]),
        ("unknown_key", {"g": ["x"], "r": "z", "reward": "y"}, ["reward", "schema.json"]),
        ("column_twice", {"g": ["x", "y"], "r": "y"}, ["`y`"]),
        ("no_latents", {"g": [], "r": "z"}, ["schema.json", "latent"]),
        ("not_json", "{g: x", ["schema.json"]),
        ("name_with_at", {"g": ["x"], "r": "z", "t": "y@1"}, ["y@1"]),
    ]:
        cases.append(Case("own-data", "schema:" + name,
                          ["adacred", "recover", "--data", "own.csv", "--schema", "schema.json"],
                          setup=with_schema(schema), must=must))
    for name, text, must in [
        ("not_a_number", "x,y,z\n1,2,3\n2,oops,4\n", ["own.csv", "y (#1)", "oops"]),
        ("short_row", "x,y,z\n1,2,3\n2,3\n", ["own.csv", "line 3"]),
        ("header_only", "x,y,z\n", ["own.csv"]),
        ("duplicate_header", "x,y,x,z\n1,2,3,4\n", ["own.csv", "`x`"]),
        ("nan_value", "x,y,z\n1,2,3\n2,nan,4\n", ["own.csv", "y"]),
    ]:
        cases.append(Case("own-data", "csv:" + name,
                          ["adacred", "recover", "--data", "own.csv", "--g", "x,y", "--r", "z"],
                          setup=lambda ctx, t=text: write_own(ctx, t), must=must))
    cases.append(Case("own-data", "flags:no_r", ["adacred", "recover", "--data", "own.csv", "--g", "x"],
                      setup=write_own, must=["--r"]))
    cases.append(Case("own-data", "ci_test:unknown_name",
                      ["adacred", "ci-test", "--data", "own.csv", "--g", "x,y", "--r", "z", "--x", "w@-1", "--y", "x@0"],
                      setup=write_own, must=["`w`", "x, y, z"]))
    cases.append(Case("own-data", "ok:recover_with_names",
                      ["adacred", "recover", "--data", "own.csv", "--g", "x,y", "--r", "z"],
                      setup=write_own, expect="any", must=[]))

    def ds(ctx):
        ctx.copy_base("ds", "ds")

    def ds_and(name, data):
        def setup(ctx):
            ctx.copy_base("ds", "ds")
            ctx.write(name, data)
        return setup

    cases.append(Case("own-data", "export:into_a_file",
                      ["adacred", "recover", "--data", "ds", "--export", "ds/masks.json"],
                      setup=ds, must=["masks.json"]))
    cases.append(Case("own-data", "score:missing_estimate",
                      ["adacred", "score", "--truth", "ds", "--estimate", "nope.npy"],
                      setup=ds, must=["nope.npy"]))
    cases.append(Case("own-data", "score:wrong_shape",
                      ["adacred", "score", "--truth", "ds", "--estimate", "g.npy"],
                      setup=ds_and("g.npy", npy_bytes([[0.0, 1.0], [1.0, 0.0]])), must=["g.npy"]))
    cases.append(Case("own-data", "score:truncated_npy",
                      ["adacred", "score", "--truth", "ds", "--estimate", "g.npy"],
                      setup=ds_and("g.npy", npy_bytes([[0.0, 1.0], [1.0, 0.0]], truncate=90)), must=["g.npy"]))
    cases.append(Case("own-data", "score:credit_out_of_range",
                      ["adacred", "score", "--truth", "ds", "--estimate-credit", "1,99"],
                      setup=ds, must=["99"]))
    cases.append(Case("own-data", "score:bad_edges_csv",
                      ["adacred", "score", "--truth", "ds", "--estimate", "e.csv"],
                      setup=ds_and("e.csv", "source,target,lag\ng0,zz,1\n"), must=["e.csv", "zz"]))
    cases.append(Case("own-data", "score:masks_typo",
                      ["adacred", "score", "--truth", "ds", "--estimate", "m.json"],
                      setup=ds_and("m.json", '{"g_to_gg": []}'), must=["m.json", "g_to_gg"]))
    return cases


# ---- dataset directory commits


def refs_equal(d, ref):
    """All files named by ref's manifest have the same bytes in d."""
    man = json.load(open(os.path.join(ref, "manifest.json")))
    for f in man["files"]:
        p = os.path.join(d, f["name"])
        if not os.path.exists(p) or sha256(p) != f["sha256"]:
            return False
    return True


def grade_after_fault(ctx, base_old, base_new, what):
    """After an interrupted overwrite of ds (old = base_old, new = base_new): recover must read
    a consistent dataset (all old or all new) or refuse it."""
    r = ctx.run(["adacred", "recover", "--data", "ds", "--json"])
    c = crash_verdict(r)
    if c:
        return c[0], f"{what}: recover {c[1]}"
    if r.rc == 0:
        old, new = refs_equal(ctx.p("ds"), base_old), refs_equal(ctx.p("ds"), base_new)
        if not (old or new):
            try:
                seed = json.load(open(ctx.p("ds", "config.json"))).get("seed")
            except Exception:  # noqa: BLE001
                seed = "?"
            return BAD, f"{what}: recover exit 0 on a mixed dataset (config seed {seed}, files neither all old nor all new)"
        return GOOD, f"{what}: consistent {'old' if old else 'new'} dataset"
    if r.rc == 2 and missing_substrings(r.err, [("incomplete", "manifest", "changed", "missing", "interrupted")]) == []:
        return GOOD, f"{what}: refused ({first_line(r.err)[:80]})"
    return WEAK, f"{what}: recover exit {r.rc}: {first_line(r.err)}"


def kill_cases(have_strace):
    cases = []
    BIG = ["--episodes", "1000", "--horizon", "100"]

    def gen_cmd(seed, force=True):
        return ["adacred", "generate", "--seed", str(seed)] + BIG + ["--out", "ds"] + (["--force"] if force else [])

    def cleanup_check(ctx):
        """A later generate --force must clean temps and give a readable dataset."""
        r = ctx.run(gen_cmd(3))
        c = crash_verdict(r)
        if c:
            return c
        if r.rc != 0:
            return WEAK, f"later generate --force failed: {first_line(r.err)}"
        left = leaked_temps(ctx.p("ds"))
        if left:
            return BAD, f"later generate --force left temp files: {left[:3]}"
        r = ctx.run(["adacred", "recover", "--data", "ds"])
        if r.rc != 0:
            return BAD, f"dataset unreadable after a clean regenerate: {first_line(r.err)}"
        return None

    for frac in (0.03, 0.1, 0.2, 0.35, 0.5, 0.65, 0.8, 0.9, 0.97):
        def custom(ctx, frac=frac):
            shutil.copytree(ctx.base["big1"], ctx.p("ds"))
            total = ctx.base["big_secs"]
            delay = frac * total
            ctx.runner.wait_bin()
            p = subprocess.Popen(ctx.runner.argv(gen_cmd(2)), cwd=ctx.d, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL, start_new_session=True,
                                 preexec_fn=ctx.runner.limits)
            time.sleep(delay)
            os.kill(p.pid, signal.SIGKILL)
            rc = p.wait()
            what = f"SIGKILL at {delay:.2f}s (rc {rc})"
            v = grade_after_fault(ctx, ctx.base["big1"], ctx.base["big2"], what)
            if v[0] == BAD:
                return v
            c = cleanup_check(ctx)
            return c if c else v
        cases.append(Case("commits", f"sigkill_overwrite_{int(frac * 100)}pct", custom=custom))

    if have_strace:
        for n in range(1, 13):
            for mode in ("kill", "eio"):
                inj = "signal=SIGKILL" if mode == "kill" else "error=EIO"

                def custom(ctx, n=n, mode=mode, inj=inj):
                    shutil.copytree(ctx.base["big1s"], ctx.p("ds"))
                    cmd = ["strace", "-f", "-qq", "-o", "/dev/null", "-e", "trace=rename,renameat,renameat2",
                           "-e", f"inject=rename,renameat,renameat2:{inj}:when={n}",
                           "adacred", "generate", "--seed", "2", "--episodes", "20", "--horizon", "30",
                           "--out", "ds", "--force"]
                    r = ctx.run(cmd)
                    if "panicked at" in r.err:
                        return BAD, f"rename #{n} {mode}: generate panicked: {first_line(r.err, 'panicked')}"
                    what = f"rename #{n} {mode} (generate rc {r.rc})"
                    if mode == "eio":
                        left = leaked_temps(ctx.p("ds"))
                        if left:
                            return BAD, f"{what}: temp files leaked: {left[:3]}"
                        if r.rc == 0 and not refs_equal(ctx.p("ds"), ctx.base["big2s"]):
                            return BAD, f"{what}: exit 0 although a rename failed"
                        if r.rc != 0 and "ds" not in r.err:
                            v0 = (WEAK, f"{what}: error does not name the path: {first_line(r.err)}")
                        else:
                            v0 = None
                    v = grade_after_fault(ctx, ctx.base["big1s"], ctx.base["big2s"], what)
                    if v[0] == BAD:
                        return v
                    r2 = ctx.run(["adacred", "generate", "--seed", "3", "--episodes", "20", "--horizon", "30",
                                  "--out", "ds", "--force"])
                    if r2.rc != 0:
                        return WEAK, f"{what}: later generate --force failed: {first_line(r2.err)}"
                    left = leaked_temps(ctx.p("ds"))
                    if left:
                        return BAD, f"{what}: later generate --force left temps: {left[:3]}"
                    if mode == "eio" and v0:
                        return v0
                    return v
                cases.append(Case("commits", f"strace_rename{n}_{mode}", custom=custom))

    # refusing a non-empty --out without --force
    def setup_ne(ctx):
        ctx.copy_base("ds", "ds")
    cases.append(Case("commits", "non_empty_out_without_force",
                      ["adacred", "generate", "--seed", "2", "--episodes", "5", "--horizon", "10", "--out", "ds"],
                      setup=setup_ne, must=["ds", ("--force", "not empty", "non-empty")],
                      check=None))

    def setup_foreign(ctx):
        os.makedirs(ctx.p("ds"))
        ctx.write("ds/notes.txt", "my notes")

    def check_foreign(ctx, r):
        if not os.path.exists(ctx.p("ds", "notes.txt")):
            return BAD, "generate --force deleted a user file (notes.txt)"
    cases.append(Case("commits", "non_empty_foreign_without_force",
                      ["adacred", "generate", "--seed", "2", "--episodes", "5", "--horizon", "10", "--out", "ds"],
                      setup=setup_foreign, must=["ds", ("--force", "not empty", "non-empty")]))
    cases.append(Case("commits", "force_keeps_foreign_file",
                      ["adacred", "generate", "--seed", "2", "--episodes", "5", "--horizon", "10", "--out", "ds", "--force"],
                      setup=setup_foreign, expect="ok", check=check_foreign))

    def setup_pds(ctx):
        ctx.copy_base("pds", "ds")

    def check_no_stale(ctx, r):
        stale = [f for f in ("observations.npy", "observations.json") if os.path.exists(ctx.p("ds", f))]
        if stale:
            return BAD, f"stale {stale} left after --force with identity observations"
        r2 = ctx.run(["adacred", "recover", "--data", "ds"])
        if r2.rc != 0:
            return BAD, f"dataset unreadable after --force: {first_line(r2.err)}"
    cases.append(Case("commits", "force_after_patches_no_stale_observations",
                      ["adacred", "generate", "--seed", "2", "--episodes", "5", "--horizon", "10", "--out", "ds", "--force"],
                      setup=setup_pds, expect="ok", check=check_no_stale))

    def check_train_rejects(ctx, r):
        r2 = ctx.run(["adacred", "train", "--data", "ds", "--config", "model.json", "--out", "run"])
        if r2.rc == 0:
            return BAD, "train accepted the regenerated identity dataset (stale patch observations used)"

    def setup_pds2(ctx):
        ctx.copy_base("pds", "ds")
        ctx.write("model.json", json.dumps(TINY_RUN))
    cases.append(Case("commits", "force_after_patches_train_refuses",
                      ["adacred", "generate", "--seed", "2", "--episodes", "5", "--horizon", "10", "--out", "ds", "--force"],
                      setup=setup_pds2, expect="ok", check=check_train_rejects))

    def setup_out_is_file(ctx):
        ctx.write("ds", "x")
    cases.append(Case("commits", "out_is_a_file",
                      ["adacred", "generate", "--seed", "2", "--episodes", "5", "--horizon", "10", "--out", "ds", "--force"],
                      setup=setup_out_is_file, must=["ds", ("not a directory", "file", "exists")]))

    # integrity
    def setup_tamper(ctx):
        ctx.copy_base("ds", "ds")
        with open(ctx.p("ds", "trajectories.csv"), "a") as f:
            f.write("19,30," + ",".join(["0.0"] * 13) + "\n")
    cases.append(Case("commits", "tampered_csv_refused", ["adacred", "recover", "--data", "ds"],
                      setup=setup_tamper, must=["trajectories.csv", ("manifest", "changed", "sha", "hash", "size")]))

    def setup_tamper_masks(ctx):
        ctx.copy_base("ds", "ds")
        m = base_masks(ctx)
        m["g_to_r"][1] = 1 - m["g_to_r"][1]
        ctx.write("ds/masks.json", json.dumps(m))
    cases.append(Case("commits", "tampered_masks_refused", ["adacred", "recover", "--data", "ds"],
                      setup=setup_tamper_masks, must=["masks.json", ("manifest", "changed", "sha", "hash", "size")]))

    def setup_incomplete(ctx):
        ctx.copy_base("ds", "ds")
        mp = ctx.p("ds", "manifest.json")
        man = json.load(open(mp))
        man["complete"] = False
        json.dump(man, open(mp, "w"))
    for cmd in (["recover", "--data", "ds"], ["learn-masks", "--data", "ds"], ["verify", "--data", "ds", "--out", "rep"],
                ["ci-test", "--data", "ds", "--x", "g1@-1", "--y", "g0@0"]):
        cases.append(Case("commits", f"incomplete_manifest:{cmd[0]}", ["adacred"] + cmd, setup=setup_incomplete,
                          must=[("manifest", "incomplete")]))

    def setup_nomanifest(ctx):
        ctx.copy_base("ds", "ds")
        os.unlink(ctx.p("ds", "manifest.json"))
    cases.append(Case("commits", "missing_manifest", ["adacred", "recover", "--data", "ds"], setup=setup_nomanifest,
                      expect="any", must=["manifest"]))

    def setup_missing_file(ctx):
        ctx.copy_base("ds", "ds")
        os.unlink(ctx.p("ds", "trajectories.npy"))
    # a listed file the user deleted is not an interrupted write (the CSV copy remains): either way
    cases.append(Case("commits", "missing_listed_npy_csv_remains", ["adacred", "recover", "--data", "ds"],
                      setup=setup_missing_file, expect="any", must=["trajectories.npy"]))

    def setup_missing_both(ctx):
        ctx.copy_base("ds", "ds")
        os.unlink(ctx.p("ds", "trajectories.npy"))
        os.unlink(ctx.p("ds", "trajectories.csv"))
    cases.append(Case("commits", "missing_both_trajectories", ["adacred", "recover", "--data", "ds"],
                      setup=setup_missing_both, must=[("trajectories",)]))

    def setup_missing_masks(ctx):
        ctx.copy_base("ds", "ds")
        os.unlink(ctx.p("ds", "masks.json"))
    cases.append(Case("commits", "deleted_masks_reads_without_truth", ["adacred", "recover", "--data", "ds"],
                      setup=setup_missing_masks, expect="any", must=["masks.json"]))

    def setup_badmanifest(ctx):
        ctx.copy_base("ds", "ds")
        ctx.write("ds/manifest.json", '{"format": "adacred-dataset/1", "complete": tr')
    cases.append(Case("commits", "truncated_manifest", ["adacred", "recover", "--data", "ds"],
                      setup=setup_badmanifest, must=["manifest.json"]))

    def custom_det(ctx):
        a = ctx.run(["adacred", "generate", "--seed", "5", "--episodes", "5", "--horizon", "10", "--out", "a"])
        b = ctx.run(["adacred", "generate", "--seed", "5", "--episodes", "5", "--horizon", "10", "--out", "b"])
        if a.rc or b.rc:
            return BAD, "generate failed"
        if not refs_equal(ctx.p("b"), ctx.p("a")):
            return WEAK, "same seed gives different bytes (kill checks compare by content)"
        return GOOD, ""
    cases.append(Case("commits", "generate_deterministic", custom=custom_det))
    return cases


# ---- reruns / resumes


def rerun_cases():
    cases = []

    def train_cmd(cfg="model.json"):
        return ["adacred", "train", "--data", "pds", "--config", cfg, "--out", "run"]

    def custom_twice(ctx):
        ctx.copy_base("pds", "pds")
        ctx.write("model.json", json.dumps(TINY_RUN))
        r1 = ctx.run(train_cmd())
        if r1.rc != 0:
            return ok_verdict(r1)
        s1 = open(ctx.p("run", "summary.json"), "rb").read()
        m1 = sha256(ctx.p("run", "model.safetensors"))
        r2 = ctx.run(train_cmd())
        c = crash_verdict(r2)
        if c:
            return c
        if r2.rc != 0:
            return WEAK, f"second train exit {r2.rc}: {first_line(r2.err)}"
        s2 = open(ctx.p("run", "summary.json"), "rb").read()
        if s1 != s2:
            return BAD, "second train rewrote summary.json (" + first_line(
                "\n".join(l for l in s2.decode().splitlines() if l.strip() and l.encode() not in s1), None) + ")"
        if sha256(ctx.p("run", "model.safetensors")) != m1:
            return BAD, "second train changed model.safetensors"
        if not missing_substrings(r2.err + r2.out, [("already", "nothing to do", "complete", "finished")]) == []:
            return WEAK, "second train is a silent no-op (no message)"
        return GOOD, ""
    cases.append(Case("reruns", "train_twice_noop", custom=custom_twice))

    def custom_other_cfg(ctx):
        ctx.copy_base("pds", "pds")
        ctx.write("model.json", json.dumps(TINY_RUN))
        ctx.write("model2.json", json.dumps(deep_merge(TINY_RUN, {"model": {"spatial_dim": 16}})))
        r1 = ctx.run(train_cmd())
        if r1.rc != 0:
            return ok_verdict(r1)
        r2 = ctx.run(train_cmd("model2.json"))
        return error_verdict(r2, [("config", "model2.json"), ("differ", "mismatch", "changed", "different",
                                                                  "same model config")])
    cases.append(Case("reruns", "train_rerun_other_config", custom=custom_other_cfg))

    def custom_other_data(ctx):
        ctx.copy_base("pds", "pds")
        ctx.copy_base("pds2", "pds2")
        ctx.write("model.json", json.dumps(deep_merge(TINY_RUN, {"train": {"stage1_steps": 40, "stage2_steps": 40}})))
        r1 = ctx.run(["adacred", "train", "--data", "pds", "--config", "model.json", "--out", "run"])
        if r1.rc != 0:
            return ok_verdict(r1)
        r2 = ctx.run(["adacred", "train", "--data", "pds2", "--config", "model.json", "--out", "run"])
        c = crash_verdict(r2)
        if c:
            return c
        if r2.rc == 0:
            if missing_substrings(r2.err + r2.out, [("pds2", "different data", "dataset differs")]):
                return WEAK, "rerun on a different dataset accepted silently (no-op or resume on other data)"
            return GOOD, "accepted with a message about the other dataset"
        return error_verdict(r2, [("data", "dataset")])
    cases.append(Case("reruns", "train_rerun_other_data", custom=custom_other_data))

    LONG = deep_merge(TINY_RUN, {"train": {"stage1_steps": 600, "stage2_steps": 600, "checkpoint_every": 50,
                                           "log_every": 10}})

    for frac in (0.3, 0.7):
        def custom_kill(ctx, frac=frac):
            ctx.copy_base("pds", "pds")
            ctx.write("model.json", json.dumps(LONG))
            # reference timing of the full run
            t0 = time.time()
            rr = ctx.run(["adacred", "train", "--data", "pds", "--config", "model.json", "--out", "ref"])
            full = time.time() - t0
            if rr.rc != 0:
                return ok_verdict(rr)
            ctx.runner.wait_bin()
            p = subprocess.Popen(ctx.runner.argv(train_cmd()), cwd=ctx.d, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL, start_new_session=True,
                                 preexec_fn=ctx.runner.limits)
            time.sleep(frac * full)
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
            r = ctx.run(train_cmd())
            c = crash_verdict(r)
            if c:
                return c[0], "resume: " + c[1]
            if r.rc != 0:
                return BAD, f"resume after kill at {frac * full:.2f}s failed (exit {r.rc}): {first_line(r.err)}"
            try:
                s = json.load(open(ctx.p("run", "summary.json")))
            except Exception as e:  # noqa: BLE001
                return BAD, f"summary.json unreadable after resume: {e}"
            if s.get("steps") != 1200:
                return BAD, f"resumed run reports steps {s.get('steps')} != 1200"
            steps = []
            for line in open(ctx.p("run", "metrics.jsonl")):
                line = line.strip()
                if not line:
                    continue
                try:
                    steps.append(json.loads(line)["step"])
                except Exception:  # noqa: BLE001
                    return BAD, "metrics.jsonl holds a torn line after kill + resume"
            dups = sorted({x for x in steps if steps.count(x) > 1})
            if dups:
                return WEAK, f"metrics.jsonl repeats steps after resume: {dups[:5]}"
            if steps != sorted(steps):
                return WEAK, "metrics.jsonl steps not increasing after resume"
            ref = json.load(open(ctx.p("ref", "summary.json")))
            if ref.get("final_loss") != s.get("final_loss"):
                return WEAK, (f"resumed run ends at final_loss {s.get('final_loss')} vs {ref.get('final_loss')} "
                              "uninterrupted (resume not deterministic)")
            return GOOD, f"killed at {frac * full:.2f}s of {full:.2f}s, resumed_from {s.get('resumed_from')}"
        cases.append(Case("reruns", f"train_kill_resume_{int(frac * 100)}pct", custom=custom_kill, timeout=120))

    # sweeps
    GRID = {"n": [300], "d": 5, "learner": ["fullci"], "seeds": [1, 2, 3]}

    def sweep(ctx, grid="g.json", out="res.jsonl", extra=()):
        return ctx.run(["adacred", "sweep", "--grid", grid, "--out", out, "--no-progress"] + list(extra))

    def lines(path):
        return [l for l in open(path).read().splitlines() if l.strip()]

    def custom_other_grid(ctx):
        ctx.write("g.json", json.dumps(GRID))
        ctx.write("g2.json", json.dumps(deep_merge(GRID, {"n": [400]})))
        r = sweep(ctx)
        if r.rc != 0:
            return ok_verdict(r)
        before = open(ctx.p("res.jsonl"), "rb").read()
        r2 = sweep(ctx, "g2.json")
        v = error_verdict(r2, ["res.jsonl", ("grid", "different", "mismatch")])
        if open(ctx.p("res.jsonl"), "rb").read() != before and v[0] != BAD:
            return BAD, "results file modified by the refused resume"
        if r2.rc == 0:
            return BAD, f"resume with another grid accepted: results file now {len(lines(ctx.p('res.jsonl')))} lines"
        return v
    cases.append(Case("reruns", "sweep_resume_other_grid", custom=custom_other_grid))

    def custom_other_shard(ctx):
        ctx.write("g.json", json.dumps(GRID))
        r = sweep(ctx, extra=["--shard", "1/2"])
        if r.rc != 0:
            return ok_verdict(r)
        r2 = sweep(ctx, extra=["--shard", "2/2"])
        if r2.rc == 0:
            return BAD, "shard 2/2 accepted into shard 1/2's results file"
        return error_verdict(r2, ["res.jsonl", ("shard",)])
    cases.append(Case("reruns", "sweep_resume_other_shard", custom=custom_other_shard))

    def custom_full_then_shard(ctx):
        ctx.write("g.json", json.dumps(GRID))
        r = sweep(ctx)
        if r.rc != 0:
            return ok_verdict(r)
        r2 = sweep(ctx, extra=["--shard", "1/2"])
        if r2.rc == 0:
            return BAD, "sharded run accepted into a full run's results file"
        return error_verdict(r2, ["res.jsonl", ("shard",)])
    cases.append(Case("reruns", "sweep_full_then_shard_same_file", custom=custom_full_then_shard))

    def custom_dup(ctx):
        ctx.write("g.json", json.dumps(deep_merge(GRID, {"seeds": [1, 1, 2]})))
        r = sweep(ctx)
        c = crash_verdict(r)
        if c:
            return c
        if r.rc != 0:
            return error_verdict(r, [("seed", "duplicate")])
        keys = [json.loads(l).get("key") for l in lines(ctx.p("res.jsonl"))]
        if len(keys) != len(set(keys)):
            return BAD, f"duplicate seeds produced duplicate cells ({len(keys)} lines, {len(set(keys))} keys)"
        if missing_substrings(r.err + r.out, [("duplicate",)]):
            return WEAK, "duplicate seeds deduped silently (no message)"
        return GOOD, "deduped with a message"
    cases.append(Case("reruns", "sweep_duplicate_seeds", custom=custom_dup))

    def custom_rerun_same(ctx):
        ctx.write("g.json", json.dumps(GRID))
        r = sweep(ctx)
        if r.rc != 0:
            return ok_verdict(r)
        before = open(ctx.p("res.jsonl"), "rb").read()
        r2 = sweep(ctx)
        if r2.rc != 0:
            return WEAK, f"complete resume refused: {first_line(r2.err)}"
        if open(ctx.p("res.jsonl"), "rb").read() != before:
            return BAD, "rerunning a complete sweep changed the results file"
        return GOOD, ""
    cases.append(Case("reruns", "sweep_rerun_complete_noop", custom=custom_rerun_same))

    KGRID = {"n": [20000], "d": 10, "learner": ["fullci", "lasso"], "seeds": 12}

    for frac in (0.3, 0.7):
        def custom_kill_sweep(ctx, frac=frac):
            ctx.write("g.json", json.dumps(KGRID))
            t0 = time.time()
            rr = sweep(ctx, out="ref.jsonl")
            if rr.rc != 0:
                return ok_verdict(rr)
            delay = frac * (time.time() - t0)
            ctx.runner.wait_bin()
            p = subprocess.Popen(ctx.runner.argv(["adacred", "sweep", "--grid", "g.json", "--out", "res.jsonl",
                                                  "--no-progress"]), cwd=ctx.d, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL, start_new_session=True,
                                 preexec_fn=ctx.runner.limits)
            time.sleep(delay)
            done_before = p.poll() is not None
            try:
                os.kill(p.pid, signal.SIGKILL)
            except OSError:
                pass
            p.wait()
            n_before = len(lines(ctx.p("res.jsonl"))) if os.path.exists(ctx.p("res.jsonl")) else 0
            r = sweep(ctx)
            c = crash_verdict(r)
            if c:
                return c
            if r.rc != 0:
                return BAD, f"resume after kill failed (exit {r.rc}): {first_line(r.err)}"
            ls = lines(ctx.p("res.jsonl"))
            try:
                keys = [json.loads(l)["key"] for l in ls]
            except Exception:  # noqa: BLE001
                return BAD, "results file holds a torn line after kill + resume"
            if len(keys) != len(set(keys)):
                return BAD, f"duplicate cells after kill + resume ({len(keys)} lines, {len(set(keys))} keys)"
            if len(keys) != 24:
                return BAD, f"{len(keys)} cells after resume, expected 24"
            note = " (sweep finished before the kill)" if done_before else ""
            ref = sorted(lines(ctx.p("ref.jsonl")))
            if sorted(ls) != ref:
                return WEAK, "resumed results differ from an uninterrupted run (same grid)"
            return GOOD, f"killed at {delay:.2f}s with {n_before} cells written{note}"
        cases.append(Case("reruns", f"sweep_kill_resume_{int(frac * 100)}pct", custom=custom_kill_sweep,
                          timeout=120))

    def custom_torn(ctx):
        ctx.write("g.json", json.dumps(GRID))
        r = sweep(ctx)
        if r.rc != 0:
            return ok_verdict(r)
        data = open(ctx.p("res.jsonl")).read().splitlines()
        ctx.write("res.jsonl", "\n".join(data[:-1]) + "\n" + data[-1][: len(data[-1]) // 2])
        r2 = sweep(ctx)
        c = crash_verdict(r2)
        if c:
            return c
        if r2.rc == 0:
            try:
                keys = [json.loads(l)["key"] for l in lines(ctx.p("res.jsonl"))]
            except Exception:  # noqa: BLE001
                return BAD, "resume kept a torn last line"
            if len(keys) != 3 or len(set(keys)) != 3:
                return BAD, f"resume over a torn line gives {len(keys)} lines"
            return GOOD, "torn last line repaired"
        return error_verdict(r2, ["res.jsonl", ("line",)])
    cases.append(Case("reruns", "sweep_resume_torn_last_line", custom=custom_torn))

    for name, text, must in (("unknown_key", json.dumps(deep_merge(GRID, {"seedz": 3})), ["seedz"]),
                             ("empty_seeds", json.dumps(deep_merge(GRID, {"seeds": []})), ["seeds"]),
                             ("n_zero", json.dumps(deep_merge(GRID, {"n": [0]})), [("n",)]),
                             ("bad_learner", json.dumps(deep_merge(GRID, {"learner": ["bogus"]})), ["bogus"]),
                             ("toml_syntax", "n = [300\nd = 5\n", [("line",)])):
        ext = "toml" if name.startswith("toml") else "json"

        def setup(ctx, text=text, ext=ext):
            ctx.write(f"g.{ext}", text)
        cases.append(Case("reruns", "sweep_grid:" + name,
                          ["adacred", "sweep", "--grid", f"g.{ext}", "--out", "res.jsonl", "--no-progress"],
                          setup=setup, must=[f"g.{ext}"] + must))
    for name, shard in (("shard_0_of_2", "0/2"), ("shard_3_of_2", "3/2"), ("shard_garbage", "x")):
        def setup(ctx):
            ctx.write("g.json", json.dumps(GRID))
        cases.append(Case("reruns", "sweep:" + name,
                          ["adacred", "sweep", "--grid", "g.json", "--out", "res.jsonl", "--shard", shard],
                          setup=setup, must=["shard"]))

    cases.append(Case("reruns", "sweep_out_in_missing_dir",
                      ["adacred", "sweep", "--grid", "g.json", "--out", "nodir/res.jsonl", "--no-progress"],
                      setup=lambda c: c.write("g.json", json.dumps(GRID)), expect="any",
                      must=[("nodir",)]))

    def custom_merge_missing(ctx):
        ctx.write("g.json", json.dumps(GRID))
        r = sweep(ctx, out="p1.jsonl", extra=["--shard", "1/2"])
        if r.rc != 0:
            return ok_verdict(r)
        r2 = ctx.run(["adacred", "sweep", "merge", "--grid", "g.json", "--out", "m.jsonl", "p1.jsonl"])
        return error_verdict(r2, [("missing", "absent", "cell")])
    cases.append(Case("reruns", "sweep_merge_missing_shard", custom=custom_merge_missing))

    def custom_merge_dup(ctx):
        ctx.write("g.json", json.dumps(GRID))
        r1 = sweep(ctx, out="p1.jsonl", extra=["--shard", "1/2"])
        r2 = sweep(ctx, out="p2.jsonl", extra=["--shard", "2/2"])
        if r1.rc or r2.rc:
            return ok_verdict(r1 if r1.rc else r2)
        r3 = ctx.run(["adacred", "sweep", "merge", "--grid", "g.json", "--out", "m.jsonl", "p1.jsonl", "p2.jsonl",
                      "p1.jsonl"])
        return error_verdict(r3, [("duplicate", "twice", "more than once", "more than one")])
    cases.append(Case("reruns", "sweep_merge_duplicate_shard", custom=custom_merge_dup))
    return cases


# ---- query JSONL


def query_cases():
    cases = []
    Q = '{"x":["g0@1"],"y":["r@3"],"given":[]}'

    def qcase(name, text, expect="err", must=(), horizon="5", check=None, names_file=True, **kw):
        def setup(ctx):
            ctx.copy_base("ds", "ds")
            ctx.write("q.jsonl", text)
        cases.append(Case("queries", name, ["adacred", "dsep", "--masks", "ds/masks.json", "--horizon", horizon,
                                            "--queries", "q.jsonl"], setup=setup, expect=expect,
                          must=(["q.jsonl"] if names_file else []) + list(must), check=check, **kw))

    def n_lines(k):
        def check(ctx, r):
            outl = [l for l in r.out.splitlines() if l.strip()]
            if len(outl) != k:
                return WEAK, f"{len(outl)} output lines for {k} queries"
        return check
    qcase("ok", Q + "\n" + Q + "\n", expect="ok", check=n_lines(2))
    qcase("bom", "\ufeff" + Q + "\n", expect="ok", check=n_lines(1))
    qcase("crlf", Q + "\r\n" + Q + "\r\n", expect="ok", check=n_lines(2))
    qcase("no_trailing_newline", Q, expect="ok", check=n_lines(1))
    qcase("empty_lines", Q + "\n\n" + Q + "\n\n", expect="any", must=[("line 2", ":2")], check=n_lines(2))
    qcase("empty_file", "", expect="any", must=[("empty",)], check=n_lines(0))
    qcase("unknown_key", '{"x":["g0@1"],"y":["r@3"],"givn":[]}\n', must=["givn", ("line 1", ":1")])
    qcase("unknown_key_line3", Q + "\n" + Q + '\n{"x":["g0@1"],"y":["r@3"],"z":[]}\n', must=[("line 3", ":3")])
    qcase("bad_var_name", '{"x":["q0@1"],"y":["r@3"],"given":[]}\n', must=["q0", ("line 1", ":1")])
    qcase("var_out_of_range", '{"x":["g99@1"],"y":["r@3"],"given":[]}\n', must=["g99"])
    qcase("time_out_of_range", '{"x":["g0@9"],"y":["r@3"],"given":[]}\n', must=[("g0@9", "horizon")])
    qcase("negative_time", '{"x":["g0@-1"],"y":["r@3"],"given":[]}\n', must=["g0@-1"])
    qcase("missing_at", '{"x":["g0"],"y":["r@3"],"given":[]}\n', must=["g0"])
    qcase("x_not_list", '{"x":"g0@1","y":["r@3"],"given":[]}\n', expect="any", must=[("x",)])
    qcase("empty_x", '{"x":[],"y":["r@3"],"given":[]}\n', expect="any", must=[("x", "empty")])
    qcase("x_in_given", '{"x":["g0@1"],"y":["r@3"],"given":["g0@1"]}\n', expect="any", must=[("g0@1",)])
    qcase("not_json", "hello\n", must=[("line 1", ":1")])
    qcase("truncated_line", Q[:-5] + "\n", must=[("line 1", ":1")])
    qcase("array_line", "[1,2]\n", must=[("line 1", ":1")])
    qcase("huge_horizon_1e9", Q + "\n", expect="any", horizon="1000000000", must=[("horizon",)],
          silent_limit=15, progress_grace=10, names_file=False)
    qcase("huge_horizon_1e5", Q + "\n", expect="any", horizon="100000", must=[("horizon",)],
          silent_limit=15, progress_grace=10, names_file=False)
    qcase("horizon_u64_overflow", Q + "\n", horizon="99999999999999999999999", must=[("horizon",)],
          names_file=False)

    def setup_mf(ctx):
        ctx.copy_base("ds", "ds")
    cases.append(Case("queries", "missing_file", ["adacred", "dsep", "--masks", "ds/masks.json", "--horizon", "5",
                                                  "--queries", "nope.jsonl"], setup=setup_mf, must=["nope.jsonl"]))
    cases.append(Case("queries", "single_bad_var", ["adacred", "dsep", "--masks", "ds/masks.json", "--horizon", "5",
                                                    "--x", "g0@@1", "--y", "r@3"], setup=setup_mf, must=["g0@@1"]))
    cases.append(Case("queries", "single_no_x", ["adacred", "dsep", "--masks", "ds/masks.json", "--horizon", "5",
                                                 "--y", "r@3"], setup=setup_mf, must=[("--x", "x")]))
    return cases


# ---- plot


def plot_cases():
    cases = []

    def metric_line(step, v):
        return ('{"step":%d,"stage":1,"loss":%s,"action_loss":%s,"eff_loss":0.0,"spatial_keep":1.0,'
                '"temporal_keep":1.0,"lr":0.0005,"grad_norm":1.0,"elapsed_s":0.1}' % (step, v, v))

    def mk(values):
        return "\n".join(metric_line(5 * (i + 1), v) for i, v in enumerate(values)) + "\n"

    def check_svg(ctx, r):
        svgs = glob.glob(ctx.p("fig", "*.svg"))
        if not svgs:
            return WEAK, "exit 0 but no SVG written"

    variants = [
        ("ok", mk(["0.5", "0.4", "0.3"]), "ok", []),
        ("huge_pm_1.797e308", mk(["1.797e308", "-1.797e308", "0.3", "1.797e308"]), "any", [("finite", "range", "large")]),
        ("only_huge", mk(["1.797e308", "1.797e308"]), "any", [("finite", "range", "large")]),
        ("nan_literal", mk(["NaN", "0.4"]), "any", [("line 1", ":1", "nan")]),
        ("null_values", mk(["null", "0.4"]), "any", [("loss", "null")]),
        ("single_point", mk(["0.5"]), "any", []),
        ("empty_file", "", "err", [("empty", "no ")]),
        ("garbage", "not json\n", "err", [("line 1", ":1")]),
        ("torn_last_line", mk(["0.5", "0.4"]) + metric_line(15, "0.3")[:30], "any", [("line 3", ":3")]),
        ("tiny_values_1e-300", mk(["1e-300", "2e-300", "3e-300"]), "ok", []),
        ("decreasing_steps", "\n".join([metric_line(10, "0.5"), metric_line(5, "0.4")]) + "\n", "any", [("step",)]),
    ]
    for name, text, expect, must in variants:
        def setup(ctx, text=text):
            ctx.write("metrics.jsonl", text)
        cases.append(Case("plot", "metrics:" + name,
                          ["adacred", "plot", "--results", "metrics.jsonl", "--out", "fig", "--kind", "training"],
                          setup=setup, expect=expect, must=["metrics.jsonl"] + must, check=check_svg,
                          timeout=20))
        cases.append(Case("plot", "metrics-auto:" + name,
                          ["adacred", "plot", "--results", "metrics.jsonl", "--out", "fig"],
                          setup=setup, expect=expect, must=["metrics.jsonl"] + must, check=check_svg, timeout=20))

    def check_once(ctx, r):
        pass

    def missing_verdict_case(ctx):
        r = ctx.run(["adacred", "plot", "--results", "nope.jsonl", "--out", "fig"])
        v = error_verdict(r, ["nope.jsonl", ("no such", "not found", "does not exist", "missing")])
        n = sum(1 for l in r.err.splitlines() if "nope.jsonl" in l)
        if v[0] != BAD and n > 1:
            return WEAK, f"error printed {n} times"
        return v
    cases.append(Case("plot", "missing_file_error_once", custom=missing_verdict_case))

    def setup_sw(ctx):
        ctx.write("res.jsonl", '{"index":0,"key":"k","params":{"n":1e308,"seed":1,"learner":"fullci","d":5},'
                               '"result":{"exact":true,"shd":1.797e308,"tp":1,"fp":0,"fn":0,"tn":1}}\n')
    cases.append(Case("plot", "sweep_results_huge_values", ["adacred", "plot", "--results", "res.jsonl", "--out", "fig"],
                      setup=setup_sw, expect="any", must=["res.jsonl"], check=check_svg, timeout=20))
    cases.append(Case("plot", "bad_kind", ["adacred", "plot", "--results", "m.jsonl", "--out", "fig", "--kind", "pie"],
                      setup=lambda c: c.write("m.jsonl", mk(["0.5"])), must=["pie"]))
    cases.append(Case("plot", "out_is_file", ["adacred", "plot", "--results", "m.jsonl", "--out", "fig"],
                      setup=lambda c: (c.write("m.jsonl", mk(["0.5", "0.4"])), c.write("fig", "x")),
                      must=["fig"]))
    return cases


# ---- scale


def scale_cases():
    cases = []

    def progress_or_fast(ctx, r, fast=5.0):
        if r.killed_silent:
            return BAD, f"ran silently for {r.secs:.0f} s (no progress, no estimate; stopped by the battery)"
        if r.killed_after_progress:
            return GOOD, (f"note/progress on stderr within {r.first_err:.1f} s (stopped by the battery after "
                          f"{r.secs:.0f} s): {first_line(r.err)[:90]}")
        c = crash_verdict(r)
        if c:
            return c
        if r.rc == 0 and r.secs <= fast:
            return GOOD, f"finished in {r.secs:.1f} s"
        if r.rc == 0:
            if r.first_err is not None and r.first_err < 10:
                return GOOD, f"{r.secs:.0f} s with progress on stderr"
            return WEAK, f"took {r.secs:.0f} s, first stderr output after {r.first_err}"
        if r.rc == -signal.SIGKILL or r.rc == 137:
            return GOOD, f"showed progress within {r.first_err:.1f} s (stopped by the battery)"
        if r.rc == 2 and any(ch.isdigit() for ch in r.err):
            return GOOD, "refused with an estimate: " + first_line(r.err)[:80]
        return WEAK, f"exit {r.rc}: {first_line(r.err)}"

    def setup_chain(ctx, d=100):
        ctx.write("chain.json", json.dumps(chain_masks(d)))

    for d in (30, 100):
        def custom(ctx, d=d):
            setup_chain(ctx, d)
            r = ctx.run(["adacred", "truth", "--masks", "chain.json"], silent_limit=10, progress_grace=10)
            return progress_or_fast(ctx, r)
        cases.append(Case("scale", f"truth_chain_d{d}", custom=custom))

    def custom_dsep_chain(ctx):
        setup_chain(ctx, 100)
        r = ctx.run(["adacred", "dsep", "--masks", "chain.json", "--horizon", "400", "--x", "g0@0", "--y", "r@400"],
                    silent_limit=10, progress_grace=10)
        return progress_or_fast(ctx, r)
    cases.append(Case("scale", "dsep_chain_d100_h400", custom=custom_dsep_chain))

    for name, args in (("generate_d2000", ["--d", "2000", "--episodes", "2", "--horizon", "5"]),
                       ("generate_d2000_stream", ["--d", "2000", "--episodes", "2", "--horizon", "5", "--stream"]),
                       ("generate_d500", ["--d", "500", "--episodes", "2", "--horizon", "5"]),
                       ("generate_episodes_1e9", ["--episodes", "1000000000", "--horizon", "100"]),
                       ("generate_horizon_1e12", ["--episodes", "1", "--horizon", "1000000000000"])):
        def custom(ctx, args=args):
            r = ctx.run(["adacred", "generate", "--seed", "1", "--out", "out"] + args, silent_limit=10, progress_grace=10)
            return progress_or_fast(ctx, r)
        cases.append(Case("scale", name, custom=custom))

    def custom_d1001(ctx):
        r = ctx.run(["adacred", "generate", "--seed", "1", "--out", "out", "--d", "100000", "--episodes", "2",
                     "--horizon", "5"], silent_limit=10, progress_grace=10)
        if r.rc == 2:
            return error_verdict(r, [("--d", "d =", "structure.d")])
        return progress_or_fast(ctx, r)
    cases.append(Case("scale", "generate_d100000", custom=custom_d1001))
    return cases


# ---- permissions


def perm_cases():
    cases = []

    def bad_modes(root):
        bad = []
        for dp, dns, fns in os.walk(root):
            for fn in fns:
                if fn.startswith(".battery"):
                    continue
                mode = os.stat(os.path.join(dp, fn)).st_mode & 0o777
                if mode != 0o644:
                    bad.append(f"{os.path.relpath(os.path.join(dp, fn), root)}={oct(mode)}")
        return bad

    def perm_custom(cmds, roots, setup=None):
        def custom(ctx):
            if setup:
                setup(ctx)
            for cmd in cmds:
                r = ctx.run(cmd)
                c = crash_verdict(r)
                if c:
                    return c
                if r.rc not in (0, 1) or (r.rc == 1 and cmd[1] != "verify"):
                    return WEAK, f"{cmd[1]} exit {r.rc}: {first_line(r.err)}"
            bad = []
            for root in roots:
                if not os.path.exists(ctx.p(root)):
                    return WEAK, f"{root} not written"
                bad += [f"{root}/{b}" for b in bad_modes(ctx.p(root))]
            if bad:
                return BAD, "not 0644 under umask 022: " + ", ".join(bad[:6])
            return GOOD, ""
        return custom

    cases.append(Case("permissions", "generate", custom=perm_custom(
        [["adacred", "generate", "--seed", "1", "--episodes", "5", "--horizon", "10", "--out", "ds"]], ["ds"])))
    cases.append(Case("permissions", "generate_stream_patches", custom=perm_custom(
        [["adacred", "generate", "--seed", "1", "--episodes", "5", "--horizon", "10", "--observation", "patches",
          "--stream", "--out", "ds"]], ["ds"])))
    cases.append(Case("permissions", "generate_force_overwrite", custom=perm_custom(
        [["adacred", "generate", "--seed", "1", "--episodes", "5", "--horizon", "10", "--out", "ds"],
         ["adacred", "generate", "--seed", "2", "--episodes", "5", "--horizon", "10", "--out", "ds", "--force"]],
        ["ds"])))
    cases.append(Case("permissions", "verify_report_and_save_data", custom=perm_custom(
        [["adacred", "verify", "--config", "c.toml", "--out", "rep", "--save-data", "sd"]], ["rep", "sd"],
        setup=lambda c: c.write("c.toml", GEN_TOML_OK)), timeout=120))

    def setup_train(ctx):
        ctx.copy_base("pds", "pds")
        ctx.write("model.json", json.dumps(TINY_RUN))
    cases.append(Case("permissions", "train_run_dir", custom=perm_custom(
        [["adacred", "train", "--data", "pds", "--config", "model.json", "--out", "run"]], ["run"], setup=setup_train)))
    cases.append(Case("permissions", "plot_training", custom=perm_custom(
        [["adacred", "train", "--data", "pds", "--config", "model.json", "--out", "run"],
         ["adacred", "plot", "--results", "run", "--out", "fig"]], ["fig"], setup=setup_train)))

    def setup_sweep(ctx):
        os.makedirs(ctx.p("res"))
        ctx.write("g.json", json.dumps({"n": [300], "d": 5, "learner": ["fullci"], "seeds": [1, 2]}))
    cases.append(Case("permissions", "sweep_and_plot", custom=perm_custom(
        [["adacred", "sweep", "--grid", "g.json", "--out", "res/res.jsonl", "--no-progress"],
         ["adacred", "plot", "--results", "res/res.jsonl", "--out", "fig"]], ["res", "fig"], setup=setup_sweep)))
    return cases


# --------------------------------------------------------------------------------------------
# base data


def make_bases(runner, root):
    base = {}
    os.makedirs(root, exist_ok=True)

    def gen(key, args):
        d = os.path.join(root, key)
        t0 = time.time()
        r = runner.run(["adacred", "generate", "--out", d] + args, root, timeout=300)
        if r.rc != 0:
            sys.exit(f"cannot build base dataset {key}: {r.head()}")
        base[key] = d
        return time.time() - t0
    gen("ds", ["--seed", "1", "--episodes", "20", "--horizon", "30"])
    gen("pds", ["--seed", "1", "--episodes", "20", "--horizon", "30", "--observation", "patches"])
    gen("pds2", ["--seed", "2", "--episodes", "20", "--horizon", "30", "--observation", "patches"])
    gen("big1s", ["--seed", "1", "--episodes", "20", "--horizon", "30"])
    gen("big2s", ["--seed", "2", "--episodes", "20", "--horizon", "30"])
    gen("big1", ["--seed", "1", "--episodes", "1000", "--horizon", "100"])
    base["big_secs"] = gen("big2", ["--seed", "2", "--episodes", "1000", "--horizon", "100"])
    return base


# --------------------------------------------------------------------------------------------
# main


def all_cases(have_strace):
    return (masks_cases() + traj_cases() + config_cases() + kill_cases(have_strace) + rerun_cases()
            + query_cases() + plot_cases() + scale_cases() + perm_cases() + own_data_cases())


GROUPS = ["masks", "trajectories", "configs", "commits", "reruns", "queries", "plot", "scale", "permissions", "own-data"]


def run_case(case, runner, base, workroot, keep):
    d = tempfile.mkdtemp(prefix=f"{case.group}-", dir=workroot)
    ctx = Ctx(runner, d, base)
    t0 = time.time()
    res = None
    try:
        if case.custom:
            verdict, reason = case.custom(ctx)
            res = ctx.cmds[-1] if ctx.cmds else None
        else:
            if case.setup:
                case.setup(ctx)
            res = ctx.run(case.cmd, timeout=case.timeout, silent_limit=case.silent_limit,
                          progress_grace=case.progress_grace)
            if case.silent_limit and res.killed_silent:
                verdict, reason = BAD, f"ran silently for {res.secs:.0f} s (stopped by the battery)"
            elif res.killed_after_progress:
                verdict, reason = GOOD, f"output within {res.first_err:.1f} s (stopped by the battery)"
            elif case.expect == "err":
                verdict, reason = error_verdict(res, case.must)
            elif case.expect == "ok":
                verdict, reason = ok_verdict(res, case.check, ctx)
            elif case.expect == "verify":
                c = crash_verdict(res)
                if c:
                    verdict, reason = c
                elif res.rc in (0, 1) and os.path.exists(ctx.p("rep", "report.json")):
                    verdict, reason = GOOD, ""
                else:
                    verdict, reason = WEAK, f"valid config refused (exit {res.rc}): {first_line(res.err)}"
            else:
                verdict, reason = any_verdict(res, case.must, case.check, ctx)
    except Exception as e:  # noqa: BLE001  (a battery bug must not stop the battery)
        verdict, reason = WEAK, f"battery error: {type(e).__name__}: {e}"
    secs = time.time() - t0
    if not keep and verdict == GOOD:
        shutil.rmtree(d, ignore_errors=True)
    cmds = [" ".join(r.cmd) for r in ctx.cmds]
    return {
        "group": case.group, "name": case.name,
        "command": " ; ".join(cmds) if case.custom else " ".join(case.cmd),
        "rc": res.rc if res else None, "seconds": round(secs, 3), "verdict": verdict,
        "reason": reason, "stderr_head": res.head(6) if res else "", "dir": d if (keep or verdict != GOOD) else None,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--bin", default=os.path.join(here, "..", "target", "release", "adacred"))
    ap.add_argument("--out", default="fault-battery-out")
    ap.add_argument("--only", default=None, help="comma-separated groups: " + ", ".join(GROUPS))
    ap.add_argument("--name", default=None, help="only cases whose name contains this")
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT)
    ap.add_argument("--keep", action="store_true", help="keep the temp dirs of GOOD cases too")
    ap.add_argument("--no-strace", action="store_true")
    ap.add_argument("--mem-limit-gb", type=float, default=6.0,
                    help="address-space cap per command (0 = none); a huge allocation then aborts fast")
    args = ap.parse_args()

    os.umask(0o022)
    binary = os.path.abspath(args.bin)
    runner = Runner(binary, args.timeout, args.mem_limit_gb)
    have_strace = shutil.which("strace") is not None and not args.no_strace
    os.makedirs(args.out, exist_ok=True)
    workroot = tempfile.mkdtemp(prefix="adacred-battery-")
    only = set(args.only.split(",")) if args.only else None
    if only and not only <= set(GROUPS):
        sys.exit(f"unknown group(s) {sorted(only - set(GROUPS))}; groups: {', '.join(GROUPS)}")
    cases = [c for c in all_cases(have_strace) if (not only or c.group in only)
             and (not args.name or args.name in c.name)]
    print(f"binary {binary}; {len(cases)} cases; strace {'yes' if have_strace else 'no'}; work dir {workroot}",
          flush=True)
    base = make_bases(runner, os.path.join(workroot, "_base"))
    results = []
    jl = open(os.path.join(args.out, "battery.jsonl"), "w")
    t_all = time.time()
    for g in GROUPS:
        gcases = [c for c in cases if c.group == g]
        if not gcases:
            continue
        print(f"\n== {g} ({len(gcases)} cases)", flush=True)
        for c in gcases:
            row = run_case(c, runner, base, workroot, args.keep)
            results.append(row)
            jl.write(json.dumps(row) + "\n")
            jl.flush()
            rc = "-" if row["rc"] is None else str(row["rc"])
            print(f"  {row['verdict']:<4} {rc:>4} {row['seconds']:6.2f}s  {c.name:<48} {row['reason'][:110]}",
                  flush=True)
    jl.close()
    counts = {v: sum(1 for r in results if r["verdict"] == v) for v in (GOOD, WEAK, BAD)}
    print(f"\n== summary: {len(results)} cases in {time.time() - t_all:.0f} s: "
          f"GOOD {counts[GOOD]}  WEAK {counts[WEAK]}  BAD {counts[BAD]}")
    for v in (BAD, WEAK):
        rows = [r for r in results if r["verdict"] == v]
        if not rows:
            continue
        print(f"\n-- {v} ({len(rows)})")
        for r in rows:
            print(f"* [{r['group']}] {r['name']}: {r['reason']}")
            print(f"    $ {r['command'][:300]}")
            for l in (r["stderr_head"] or "").splitlines()[:3]:
                print(f"    | {l[:200]}")
    print(f"\nresults: {os.path.join(args.out, 'battery.jsonl')}; temp dirs of non-GOOD cases under {workroot}")
    if not args.keep and counts[WEAK] == 0 and counts[BAD] == 0:
        shutil.rmtree(workroot, ignore_errors=True)
    sys.exit(1 if counts[BAD] else 0)


if __name__ == "__main__":
    main()
