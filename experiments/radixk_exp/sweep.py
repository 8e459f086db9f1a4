"""Resumable, concurrent sweep runner for radixk-sim.

A *run point* is a dict of radixk-sim options, e.g.
    {"machine": "lens", "procs": 32, "megapixels": 4, "k": 8,
     "lb": "off", "seed": 2, "payload": "modeled"}
Keys become long options (``procs`` -> ``--procs 32``); a value of True is a
bare flag (``"trace": True`` -> ``--trace``); False and None are left out.
The runner adds ``--run-dir``, ``--json`` and ``--quiet`` itself.

Each finished point is appended at once to a JSON-lines results file as one
record (one ``os.write`` of the whole line on an O_APPEND descriptor, then
fsync), keyed by :func:`point_key`, a stable hash of the point's options.
Rerunning the same sweep reads the file first and skips every key already
recorded (successes always; failures too unless ``retry_failed``), so a crash
or Ctrl-C loses at most the points that were running. A line cut short by a
crash is ignored on reading. When a key appears more than once (a retried
failure), the last record wins.

Failures (non-zero exit, missing or unreadable JSON, timeout) are recorded
with the tail of the run's log and do not stop the sweep.

Points run in the order given, N at a time; studies order their points so a
table row completes before the next row starts (with N jobs, at most N-1
points of the next row overlap the end of a row). Progress goes to stderr.
"""

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

DEFAULT_SIM = os.environ.get("RADIXK_SIM", "/work/build/sim/radixk-sim")

# Options that name where a run writes, not what it computes: they never
# enter the key, so moving a sweep's folders does not invalidate its results.
_NOT_IN_KEY = ("run_dir", "json", "quiet")


def canonical(point):
    """The point's options as canonical JSON (sorted keys, no spaces)."""
    clean = {k: v for k, v in point.items() if k not in _NOT_IN_KEY and v is not None and v is not False}
    return json.dumps(clean, sort_keys=True, separators=(",", ":"))


def point_key(point):
    """Stable 16-hex-digit key of a run point (SHA-1 of its canonical JSON)."""
    return hashlib.sha1(canonical(point).encode("utf-8")).hexdigest()[:16]


def point_args(point):
    """radixk-sim arguments for the point's options (without run-dir/json)."""
    args = []
    for k in sorted(point):
        if k in _NOT_IN_KEY:
            continue
        v = point[k]
        if v is None or v is False:
            continue
        opt = "--" + k.replace("_", "-")
        if v is True:
            args.append(opt)
        else:
            args += [opt, str(v)]
    return args


def read_results(path):
    """Records of a JSON-lines results file by key (last record wins).

    Lines that do not parse (a line cut short by a crash) are skipped."""
    out = {}
    if not os.path.exists(path):
        return out
    with open(path, "r", encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if isinstance(rec, dict) and "key" in rec:
                out[rec["key"]] = rec
    return out


def append_record(path, record):
    """Append one record as one line, atomically enough for a crash: the
    whole line goes out in one write on an O_APPEND descriptor, then fsync.
    A partial line left by a crash ends in no newline; we start a fresh line
    in that case so the next record stays readable."""
    data = (json.dumps(record, sort_keys=True, separators=(",", ":")) + "\n").encode("utf-8")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        size = os.fstat(fd).st_size
        if size > 0:
            with open(path, "rb") as f:
                f.seek(size - 1)
                if f.read(1) != b"\n":
                    data = b"\n" + data
        n = os.write(fd, data)
        while n < len(data):  # very large records: keep writing
            n += os.write(fd, data[n:])
        os.fsync(fd)
    finally:
        os.close(fd)


def _fmt_time(s):
    if s is None:
        return "?"
    s = int(round(s))
    if s < 60:
        return "%ds" % s
    if s < 3600:
        return "%dm%02ds" % (s // 60, s % 60)
    return "%dh%02dm" % (s // 3600, (s % 3600) // 60)


def _tail(path, lines=25, max_chars=4000):
    try:
        with open(path, "r", encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError:
        return ""
    # SimGrid's configuration chatter hides the real error: drop it.
    keep = [l for l in text.splitlines() if "[xbt_cfg/INFO]" not in l and "[smpi_coll/INFO]" not in l]
    return "\n".join(keep[-lines:])[-max_chars:]


class Sweep:
    """Run a list of points, resumably.

    points      -- list of option dicts, in the order to run them
    results     -- JSON-lines results file
    runs_dir    -- folder for each point's run folder (runs_dir/<key>)
    jobs        -- concurrent simulations (default 2)
    sim         -- the radixk-sim executable (or anything with its interface)
    keep_runs   -- keep each run folder after success (needed for traces);
                   failed runs' folders are always kept
    timeout     -- seconds per point (None: no limit)
    weight      -- function point -> relative cost, for the time-left estimate
    row         -- function point -> row label, for "row done" messages
    retry_failed -- rerun points whose last record is a failure
    extra       -- function point -> dict merged into the record (labels)
    reuse       -- other results files: a pending point whose key has a
                   successful record there is not simulated again; that
                   record is copied into `results` with "reused_from" (the
                   key is a hash of every option, so it is the same
                   simulation; e.g. study 6's Radix-k half is study 5)
    """

    def __init__(self, points, results, runs_dir, jobs=2, sim=None, keep_runs=False,
                 timeout=None, weight=None, row=None, retry_failed=False, extra=None,
                 progress=True, stream=None, reuse=()):
        self.points = list(points)
        self.results = results
        self.runs_dir = runs_dir
        self.jobs = max(1, int(jobs))
        self.sim = sim or DEFAULT_SIM
        self.keep_runs = keep_runs
        self.timeout = timeout
        self.weight = weight or (lambda p: 1.0)
        self.row = row
        self.retry_failed = retry_failed
        self.extra = extra
        self.progress = progress
        self.stream = stream or sys.stderr
        self.reuse = [r for r in reuse if os.path.abspath(r) != os.path.abspath(results)]
        self._lock = threading.Lock()
        self._procs = {}
        self._stop = threading.Event()

    # -- one point -----------------------------------------------------------
    def command(self, point, run_dir):
        return [self.sim] + point_args(point) + [
            "--run-dir", run_dir, "--json", os.path.join(run_dir, "result.jsonl"), "--quiet"]

    def _run_one(self, point):
        key = point_key(point)
        run_dir = os.path.join(self.runs_dir, key)
        if os.path.isdir(run_dir):
            shutil.rmtree(run_dir, ignore_errors=True)  # leftovers of an interrupted run
        os.makedirs(run_dir, exist_ok=True)
        log = os.path.join(run_dir, "sweep.log")
        cmd = self.command(point, run_dir)
        t0 = time.time()
        status, rc, reason = "ok", None, None
        with open(log, "w") as lf:
            lf.write("$ " + " ".join(cmd) + "\n")
            lf.flush()
            proc = subprocess.Popen(cmd, stdout=lf, stderr=subprocess.STDOUT,
                                    start_new_session=True)  # own process group
            with self._lock:
                self._procs[key] = proc
            try:
                rc = proc.wait(timeout=self.timeout)
            except subprocess.TimeoutExpired:
                self._kill(proc)
                rc = proc.wait()
                status, reason = "failed", "timeout after %ss" % self.timeout
            finally:
                with self._lock:
                    self._procs.pop(key, None)
        wall = time.time() - t0
        if self._stop.is_set():
            return None  # interrupted: record nothing, the rerun redoes it
        records = []
        if status == "ok" and rc != 0:
            status, reason = "failed", "exit status %s" % rc
        if status == "ok":
            try:
                with open(os.path.join(run_dir, "result.jsonl"), "r", encoding="utf-8") as f:
                    records = [json.loads(l) for l in f if l.strip()]
                if not records:
                    raise ValueError("no JSON records")
                if not all(r.get("ok", True) for r in records):
                    status, reason = "failed", "run reported ok=false"
            except (OSError, ValueError) as e:
                status, reason = "failed", "unreadable result: %s" % e
        rec = {"key": key, "point": point, "status": status, "wall_s": round(wall, 3),
               "finished": time.strftime("%Y-%m-%dT%H:%M:%S"), "returncode": rc}
        if self.extra:
            rec.update(self.extra(point))
        if status == "ok":
            rec["records"] = records
            if self.keep_runs:
                rec["run_dir"] = run_dir
            else:
                shutil.rmtree(run_dir, ignore_errors=True)
        else:
            rec["reason"] = reason
            rec["log_tail"] = _tail(log)
            rec["run_dir"] = run_dir
        return rec

    @staticmethod
    def _kill(proc):
        try:
            os.killpg(proc.pid, signal.SIGTERM)  # the group we started
        except (ProcessLookupError, PermissionError):
            pass
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass

    # -- the sweep -----------------------------------------------------------
    def pending(self):
        done = read_results(self.results)
        seen, todo = set(), []
        for p in self.points:
            k = point_key(p)
            if k in seen:
                continue
            seen.add(k)
            r = done.get(k)
            if r is None or (r.get("status") != "ok" and self.retry_failed):
                todo.append(p)
        return todo, done

    def _take_reused(self, todo):
        """Copy into results the successful records the reuse files hold for
        points in todo; return (the points still to run, how many copied)."""
        if not self.reuse or not todo:
            return todo, 0
        found = {}
        for path in self.reuse:
            for k, r in read_results(path).items():
                if r.get("status") == "ok" and k not in found:
                    found[k] = (path, r)
        rest, n = [], 0
        for p in todo:
            hit = found.get(point_key(p))
            if hit is None:
                rest.append(p)
                continue
            rec = dict(hit[1], reused_from=os.path.relpath(hit[0], os.path.dirname(os.path.abspath(self.results))))
            if self.extra:
                rec.update(self.extra(p))
            append_record(self.results, rec)
            n += 1
        return rest, n

    def _say(self, msg):
        if self.progress:
            self.stream.write(msg + "\n")
            self.stream.flush()

    def run(self):
        """Run every pending point. Returns a summary dict. Ctrl-C (or
        SIGTERM: a batch system's or `kill`'s stop) stops the running
        simulations, records nothing for them, and raises KeyboardInterrupt."""
        if threading.current_thread() is not threading.main_thread():
            return self._run()

        def on_term(signum, frame):
            raise KeyboardInterrupt("SIGTERM")
        previous = signal.signal(signal.SIGTERM, on_term)
        try:
            return self._run()
        finally:
            signal.signal(signal.SIGTERM, previous)

    def _run(self):
        todo, done = self.pending()
        total = len({point_key(p) for p in self.points})
        skipped = total - len(todo)
        todo, reused = self._take_reused(todo)
        self._say("sweep: %d points, %d already in %s, %d%s to run with %d job(s)"
                  % (total, skipped, self.results,
                     len(todo), " (%d more copied from %s)" % (reused, ", ".join(self.reuse)) if reused else "",
                     self.jobs))
        skipped += reused
        if not todo:
            return {"total": total, "ran": 0, "failed": 0, "skipped": skipped, "reused": reused, "wall_s": 0.0}
        w_total = sum(self.weight(p) for p in todo)
        w_done = 0.0
        n_done = n_failed = 0
        t0 = time.time()
        rows_left = {}
        if self.row:
            for p in todo:
                rows_left[self.row(p)] = rows_left.get(self.row(p), 0) + 1

        finished = []  # (point, record) from worker threads
        cv = threading.Condition()
        queue = list(todo)
        running = 0

        def worker(p):
            try:
                rec = self._run_one(p)
            except Exception as e:  # a bug in the runner must not hang the sweep
                rec = {"key": point_key(p), "point": p, "status": "failed",
                       "reason": "runner error: %r" % e, "log_tail": ""}
            with cv:
                finished.append((p, rec))
                cv.notify()

        try:
            while queue or running:
                with cv:
                    while queue and running < self.jobs:
                        p = queue.pop(0)
                        threading.Thread(target=worker, args=(p,), daemon=True).start()
                        running += 1
                    while not finished:
                        cv.wait(timeout=0.5)
                    batch, finished[:] = list(finished), []
                for p, rec in batch:
                    running -= 1
                    if rec is None:
                        continue
                    append_record(self.results, rec)
                    n_done += 1
                    w_done += self.weight(p)
                    if rec["status"] != "ok":
                        n_failed += 1
                    el = time.time() - t0
                    left = el * (w_total - w_done) / w_done if w_done > 0 else None
                    self._say("[%d/%d] %s %s  %s  (%.1fs)  elapsed %s, ~%s left%s"
                              % (skipped + n_done, total, rec["status"].upper() if rec["status"] != "ok" else "ok",
                                 rec["key"], canonical(p), rec.get("wall_s", 0.0), _fmt_time(el),
                                 _fmt_time(left), (": " + rec.get("reason", "")) if rec["status"] != "ok" else ""))
                    if self.row:
                        r = self.row(p)
                        rows_left[r] -= 1
                        if rows_left[r] == 0:
                            self._say("  row %s complete" % r)
        except KeyboardInterrupt:
            self._stop.set()
            with self._lock:
                procs = list(self._procs.values())
            for proc in procs:
                self._kill(proc)
            self._say("sweep interrupted: %d point(s) recorded this time; rerun to continue" % n_done)
            self.interrupted_summary = {"total": total, "ran": n_done, "failed": n_failed, "skipped": skipped,
                                        "reused": reused, "wall_s": time.time() - t0}
            raise
        el = time.time() - t0
        self._say("sweep done: %d run (%d failed), %d skipped, %s" % (n_done, n_failed, skipped, _fmt_time(el)))
        return {"total": total, "ran": n_done, "failed": n_failed, "skipped": skipped, "reused": reused,
                "wall_s": el}


def records_for(points, results_path):
    """(point, record) for each point that has a successful record."""
    done = read_results(results_path)
    out = []
    for p in points:
        r = done.get(point_key(p))
        if r is not None and r.get("status") == "ok":
            out.append((p, r))
    return out
