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

Failures of a simulation (non-zero exit, missing or unreadable JSON,
timeout) are recorded with the tail of the run's log and do not stop the
sweep. Failures of the runner itself (the simulator cannot be started, a run
folder cannot be written, a bug on the Python side) are not results: nothing
is recorded for the point, the sweep stops and raises RunnerError, and a
rerun after the fix runs the point. (Records an older runner wrote for such
failures, reason "runner error: ...", are ignored on reading.) A rerun says
how many recorded failures it skips and that --retry-failed reruns them.

A point's options do not say everything its result depends on: the files it
reads do too (the machine file a built-in name stands for, or the one a path
names; the host calibration; a --ktable or volume file). Each new record
carries their digests (``"inputs"``, :func:`input_digests`), and a recorded
point whose files have changed since (a machine file edited for a what-if, a
new calibration) is stale (:func:`stale`): a rerun simulates it again, and
``reuse`` does not copy it. Records without digests (older runners) are
taken as they are. The simulator's own code is not in the digests: results
made by an older build of a changed cost model look current.

Before any point runs, studies call :func:`preflight` (the simulator exists
and starts, the output folders can be written, the Python modules the report
needs import): a problem is one SetupError naming it and its fix.

Points can also run as a Slurm job array (radixk_exp.slurm, backend=...),
with the same records, keys and resume: each array task appends to its own
file, which the driver merges into the results file (see merge_parts).

Points run in the order given, N at a time; studies order their points so a
table row completes before the next row starts (with N jobs, at most N-1
points of the next row overlap the end of a row). Progress goes to stderr.
"""

import fcntl
import glob
import hashlib
import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

# The repository this file belongs to (experiments/radixk_exp/sweep.py).
REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
# The simulator of the repository's own build (scripts/build.sh builds it).
BUILD_SIM = os.path.join(REPO, "build", "sim", "radixk-sim")


def default_sim():
    """$RADIXK_SIM, else the repository's own build/sim/radixk-sim."""
    return os.environ.get("RADIXK_SIM") or BUILD_SIM


class SetupError(Exception):
    """A problem found before any point runs (missing simulator, module,
    unwritable folder); the message names it and the fix."""


class RunnerError(Exception):
    """The runner itself failed (not a simulation): nothing was recorded for
    the point; fix the cause and rerun."""


def shown(path):
    """A path for messages: relative to the repository when inside it."""
    a = os.path.abspath(path)
    if a == REPO or a.startswith(REPO + os.sep):
        return os.path.relpath(a, REPO)
    return a


def check_sim(sim):
    """The simulator's absolute path, or SetupError naming the fix."""
    fix = ("build it with `bash scripts/build.sh` (in the repository), or pass --sim PATH "
           "(or set $RADIXK_SIM) to a built radixk-sim")
    if os.sep not in sim:
        found = shutil.which(sim)
        if not found:
            raise SetupError("radixk-sim %r is not on PATH: %s" % (sim, fix))
        sim = found
    a = os.path.abspath(sim)
    if not os.path.exists(a):
        where = shown(a)
        if not os.path.isabs(where):
            where += " of the repository " + REPO
        raise SetupError("radixk-sim not found at %s: %s" % (where, fix))
    if os.path.isdir(a) or not os.access(a, os.X_OK):
        raise SetupError("radixk-sim at %s is not an executable file: %s" % (shown(a), fix))
    try:
        r = subprocess.run([a, "--help"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise SetupError("radixk-sim at %s does not start (%s): %s" % (shown(a), e, fix))
    text = r.stdout.decode("utf-8", "replace")
    # only a program that cannot start at all (the loader's 126/127, missing
    # libraries) is refused here; what --help prints is the program's business
    if r.returncode in (126, 127) or "error while loading shared libraries" in text:
        tail = text.strip().splitlines()[-3:]
        raise SetupError("radixk-sim at %s does not start (`--help` exits with status %d: %s): %s"
                         % (shown(a), r.returncode, " / ".join(tail), fix))
    return a


def check_writable(folder, option):
    """Create folder if needed and write a file in it, or SetupError."""
    try:
        os.makedirs(folder, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise SetupError("cannot write to %s (%s): pass %s a writable folder"
                         % (shown(folder), e.strerror or e, option))


def check_modules(modules, why):
    for m in modules:
        try:
            importlib.import_module(m)
        except Exception as e:  # ImportError, or a broken install
            raise SetupError("Python module %s is missing for %s (%s: %s) in %s: run the study with "
                             "`scripts/study.sh NAME ...`, which uses Debian's /usr/bin/python3, after "
                             "`bash scripts/setup.sh` (it installs python3-%s)"
                             % (m, why, type(e).__name__, e, sys.executable, m))


def preflight(sim=None, folders=(), modules=(), why="the report"):
    """Check, before any point runs, what a sweep needs. sim: the simulator
    (None: not needed, e.g. --report-only); folders: (path, option) pairs to
    create and write; modules: Python modules to import. Returns the
    simulator's absolute path (or None). Raises SetupError."""
    check_modules(modules, why)
    for folder, option in folders:
        check_writable(folder, option)
    return check_sim(sim) if sim is not None else None

# Options that name where a run writes, not what it computes: they never
# enter the key, so moving a sweep's folders does not invalidate its results.
_NOT_IN_KEY = ("run_dir", "json", "quiet")


def canonical(point):
    """The point's options as canonical JSON (sorted keys, no spaces)."""
    clean = {k: v for k, v in point.items() if k not in _NOT_IN_KEY and v is not None and v is not False}
    return json.dumps(clean, sort_keys=True, separators=(",", ":"))


# Options that say how the model engine runs, not what is simulated: a point without them is
# the same simulation for either engine (validate_model.py and node_report.py match SMPI and
# model records of one point by it).
ENGINE_OPTIONS = ("engine", "model_resolve_fraction")


def without_engine(point):
    """The point's options without the engine's own (ENGINE_OPTIONS)."""
    return {k: v for k, v in point.items() if k not in ENGINE_OPTIONS}


# The files radixk-sim reads when a point does not name them: the built-in machines and the
# shipped host calibration of the repository's own build (platforms::machine_search_dirs,
# models::default_calibration_path: the source tree first).
MACHINES_DIR = os.path.join(REPO, "platforms", "machines")
DEFAULT_CALIBRATION = os.path.join(REPO, "models", "data", "calibration-default.json")


def _file_digest(path, cache):
    """SHA-1 (16 hex digits) of a file's bytes, None when it cannot be read."""
    path = os.path.abspath(path)
    try:
        st = os.stat(path)
    except OSError:
        return None
    tag = (path, st.st_size, st.st_mtime_ns)
    if tag not in cache:
        try:
            with open(path, "rb") as f:
                cache[tag] = hashlib.sha1(f.read()).hexdigest()[:16]
        except OSError:
            return None
    return cache[tag]


_DIGESTS = {}  # (path, size, mtime) -> digest, for this process


def input_digests(point, cache=None):
    """{option: digest} of the files the point's simulation reads: "machine" (a built-in
    name's file in platforms/machines, or the file the option names), "calibration" (the
    option's file or the shipped default), and every other option whose value names an
    existing file (--ktable, a volume). Paths are taken relative to the current folder, as
    radixk-sim takes them. An option naming no readable file is left out."""
    cache = _DIGESTS if cache is None else cache
    out = {}
    for opt, v in point.items():
        if opt in _NOT_IN_KEY or not isinstance(v, str) or not v:
            continue
        if opt == "machine" and os.sep not in v and not v.endswith(".json"):
            d = _file_digest(os.path.join(MACHINES_DIR, v + ".json"), cache)
        elif os.sep in v or os.path.splitext(v)[1]:
            d = _file_digest(v, cache) if os.path.isfile(v) else None
        else:
            continue
        if d is not None:
            out[opt] = d
    if "calibration" not in point:
        d = _file_digest(DEFAULT_CALIBRATION, cache)
        if d is not None:
            out["calibration"] = d
    return out


def stale(record, point=None, cache=None):
    """Whether a record was made from other input files than the point's (default: the
    record's own point) would read now: some file both name has another digest. A record
    without digests is not stale (nothing to compare)."""
    made = record.get("inputs")
    if not isinstance(made, dict) or not made:
        return False
    now = input_digests(point if point is not None else record.get("point") or {}, cache)
    return any(opt in now and now[opt] != d for opt, d in made.items())


def point_key(point):
    """Stable 16-hex-digit key of a run point (SHA-1 of its canonical JSON)."""
    return hashlib.sha1(canonical(point).encode("utf-8")).hexdigest()[:16]


def simulation_key(point):
    """The key of the simulation a point runs: its point_key, except that an explicit
    "engine": "smpi" (radixk-sim's default engine) is dropped, so that a validation
    study's SMPI point and a study's point without an engine, the same simulation,
    match (reuse). Every other option, the model engine's included, stays in it."""
    if point.get("engine") == "smpi":
        point = {k: v for k, v in point.items() if k != "engine"}
    return point_key(point)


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


def _raw_records(path):
    """Every parsable record of a JSON-lines file, in order (torn lines skipped)."""
    out = []
    try:
        f = open(path, "r", encoding="utf-8")
    except FileNotFoundError:
        return out
    with f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if isinstance(rec, dict) and "key" in rec:
                out.append(rec)
    return out


def read_results(path):
    """Records of a JSON-lines results file by key (last record wins).

    Lines that do not parse (a line cut short by a crash) are skipped."""
    out = {}
    for rec in _raw_records(path):
        if rec.get("status") != "ok" and str(rec.get("reason", "")).startswith("runner error"):
            continue  # an older runner's own failure, not a result
        out[rec["key"]] = rec
    return out


def run_dir_of(record, results):
    """The run folder of a record as a path (records hold it relative to the
    results file's folder; older ones hold an absolute path)."""
    rd = record.get("run_dir")
    if not rd:
        return None
    return rd if os.path.isabs(rd) else os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(results)), rd))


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


def append_records(path, records):
    """Append several records in one write (then fsync), as append_record."""
    if not records:
        return
    data = "".join(json.dumps(r, sort_keys=True, separators=(",", ":")) + "\n" for r in records)
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        data = data.encode("utf-8")
        size = os.fstat(fd).st_size
        if size > 0:
            with open(path, "rb") as f:
                f.seek(size - 1)
                if f.read(1) != b"\n":
                    data = b"\n" + data
        n = os.write(fd, data)
        while n < len(data):
            n += os.write(fd, data[n:])
        os.fsync(fd)
    finally:
        os.close(fd)


def parts_dir(results):
    """Where Slurm array tasks write their records: one file per task
    (<job>_<task>.jsonl), so tasks finishing at once on many nodes never
    write the same file. merge_parts moves their records into results."""
    return os.path.splitext(os.path.abspath(results))[0] + ".parts"


class _Lock:
    """An exclusive lock (flock) on a file beside the parts, for merging."""

    def __init__(self, path):
        self.path = path

    def __enter__(self):
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(self.fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)


def merge_parts(results, remove_jobs=()):
    """Append to `results` the records of the part files (Slurm array tasks)
    it does not hold yet, and return them. A part record is identified by
    (key, slurm job, slurm task), so merging is idempotent: a crash at any
    point, or two drivers merging at once (they take a lock), never loses or
    repeats a record; lines a task has not finished writing are left for the
    next merge. remove_jobs: job ids whose tasks have all ended: their part
    files are deleted once merged."""
    d = parts_dir(results)
    if not os.path.isdir(d):
        return []
    files = sorted(glob.glob(os.path.join(d, "*.jsonl")))
    if not files:
        return []
    new = []
    with _Lock(os.path.join(d, ".merge.lock")):
        have = set()
        for rec in _raw_records(results):
            sl = rec.get("slurm")
            if isinstance(sl, dict):
                have.add((rec["key"], str(sl.get("job")), str(sl.get("task"))))
        for f in files:
            for rec in _raw_records(f):
                sl = rec.get("slurm") if isinstance(rec.get("slurm"), dict) else {}
                ident = (rec["key"], str(sl.get("job")), str(sl.get("task")))
                if ident in have:
                    continue
                have.add(ident)
                new.append(rec)
        append_records(results, new)
        gone = {str(j) for j in remove_jobs}
        for f in files:
            if os.path.basename(f).split("_")[0] in gone:
                os.unlink(f)
    return new


def exit_reason(rc):
    """A failed simulation's return code in words: a negative code is the
    signal that killed it; SIGKILL that no timeout sent is most often the
    kernel's out-of-memory killer, which the reason then says, with the fix."""
    if rc is None or rc >= 0:
        return "exit status %s" % rc
    try:
        name = signal.Signals(-rc).name
    except ValueError:
        name = "signal %d" % -rc
    why = "killed by %s (exit status %d)" % (name, rc)
    if -rc == signal.SIGKILL:
        why += ("; with no timeout that is most often the kernel's out-of-memory killer (`dmesg` says): "
                "run fewer simulations at once (--jobs 1) or a smaller point, then rerun with --retry-failed")
    return why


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


def portable_log(text, run_dir, sim):
    """A log tail as a committed record may hold it: the run folder as RUN_DIR, the simulator as
    shown() names it, the repository's own files relative to it (<repo>/...)."""
    for path, name in ((os.path.abspath(run_dir), "RUN_DIR"), (os.path.abspath(sim), portable_path(sim)),
                       (REPO, "<repo>")):
        text = text.replace(path, name)
    return text


def portable_path(path):
    """A path as committed files show it: relative to the repository when inside it, else
    `<outside the repo>/` and its last part (no machine's folders)."""
    r = shown(path)
    return r if not os.path.isabs(r) else "<outside the repo>/" + os.path.basename(os.path.normpath(path))


def progress_line(n, total, rec, elapsed, left):
    """`[n/total] ok KEY {point}  (wall)  elapsed E, ~L left` (FAILED and
    the reason for a failure), as both backends print it."""
    bad = rec["status"] != "ok"
    return ("[%d/%d] %s %s  %s  (%.1fs)  elapsed %s, ~%s left%s"
            % (n, total, rec["status"].upper() if bad else "ok", rec["key"], canonical(rec["point"]),
               rec.get("wall_s", 0.0), _fmt_time(elapsed), _fmt_time(left),
               (": " + rec.get("reason", "")) if bad else ""))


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
    reuse       -- other results files: a pending point that is the same
                   simulation as a successful record there (every option
                   equal, simulation_key: an explicit "engine": "smpi" is
                   SMPI's default and counts as absent) is not simulated
                   again; that record is copied into `results` under the
                   point's own key, with "reused_from" (e.g. study 6's
                   Radix-k half is study 5; a study's SMPI points, the
                   validation study's)
    """

    def __init__(self, points, results, runs_dir, jobs=2, sim=None, keep_runs=False,
                 timeout=None, weight=None, row=None, retry_failed=False, extra=None,
                 progress=True, stream=None, reuse=(), backend=None):
        self.points = list(points)
        self.results = results
        self.runs_dir = runs_dir
        self.jobs = max(1, int(jobs))
        self.sim = sim or default_sim()
        self.backend = backend
        self.keep_runs = keep_runs
        self.timeout = timeout
        self.weight = weight or (lambda p: 1.0)
        self.row = row
        self.retry_failed = retry_failed
        self.extra = extra
        self.progress = progress
        self.stream = stream or sys.stderr
        self.reuse = [r for r in reuse if os.path.abspath(r) != os.path.abspath(results)]
        # run folders are recorded relative to this folder (the results
        # file's; a Slurm task writing a part file sets the final one's)
        self.rel_base = os.path.dirname(os.path.abspath(results))
        self.stale_count = 0  # points rerun because their input files changed (pending())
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
        log = os.path.join(run_dir, "sweep.log")
        cmd = self.command(point, run_dir)
        try:
            os.makedirs(run_dir, exist_ok=True)
            lf = open(log, "w")
        except OSError as e:
            raise RunnerError("cannot write the run folder %s (%s): pass --runs-dir a writable folder"
                              % (shown(run_dir), e.strerror or e))
        inputs = input_digests(point)  # the files as the simulation starts to read them
        t0 = time.time()
        status, rc, reason = "ok", None, None
        with lf:
            lf.write("$ " + " ".join(cmd) + "\n")
            lf.flush()
            try:
                proc = subprocess.Popen(cmd, stdout=lf, stderr=subprocess.STDOUT,
                                        start_new_session=True)  # own process group
            except OSError as e:
                raise RunnerError("cannot start %s (%s: %s): build it with `bash scripts/build.sh` or pass --sim"
                                  % (shown(self.sim), type(e).__name__, e.strerror or e))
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
        if status == "ok" and rc is not None and -rc in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            # Stopped from outside. What stops a sweep (scancel, Ctrl-C, a shutdown) signals the
            # runner too, but the simulator may die first: give the runner's own signal a moment
            # to arrive, so an interrupted point is not recorded as a failed one.
            self._stop.wait(5.0)
        if self._stop.is_set():
            return None  # interrupted: record nothing, the rerun redoes it
        records = []
        if status == "ok" and rc != 0:
            status, reason = "failed", exit_reason(rc)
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
               "finished": time.strftime("%Y-%m-%dT%H:%M:%S"), "returncode": rc,
               "inputs": inputs}
        if self.extra:
            rec.update(self.extra(point))
        # the run folder relative to the results file's folder (run_dir_of
        # reads it back), so a record names no machine's absolute path
        rel = os.path.relpath(run_dir, self.rel_base)
        if status == "ok":
            rec["records"] = records
            if self.keep_runs:
                rec["run_dir"] = rel
            else:
                shutil.rmtree(run_dir, ignore_errors=True)
        else:
            rec["reason"] = reason
            rec["log_tail"] = portable_log(_tail(log), run_dir, self.sim)
            rec["run_dir"] = rel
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
        """(points to run, recorded results by key): points without a record, failed ones with
        retry_failed, and stale ones (their input files changed since; counted in
        stale_count)."""
        self.stale_count = 0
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
            elif stale(r, p):
                todo.append(p)
                self.stale_count += 1
        return todo, done

    def _take_reused(self, todo):
        """Copy into results the successful records the reuse files hold for
        points in todo; return (the points still to run, how many copied)."""
        if not self.reuse or not todo:
            return todo, 0
        found = {}
        for path in self.reuse:
            for r in read_results(path).values():
                if r.get("status") != "ok" or not isinstance(r.get("point"), dict) or stale(r):
                    continue
                found.setdefault(simulation_key(r["point"]), (path, r))
        rest, n = [], 0
        here = os.path.dirname(os.path.abspath(self.results))
        for p in todo:
            hit = found.get(simulation_key(p))
            if hit is None or stale(hit[1], p):
                rest.append(p)
                continue
            # under this point's own key and options (a reused SMPI record may have said
            # "engine": "smpi" explicitly, or not)
            rec = dict(hit[1], key=point_key(p), point=p, reused_from=os.path.relpath(hit[0], here))
            if rec.get("run_dir"):  # relative to its own results file: rebased onto this one
                rec["run_dir"] = os.path.relpath(run_dir_of(hit[1], hit[0]), here)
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

    def failed_skipped(self, done):
        """How many of the points have a recorded failure a rerun skips."""
        if self.retry_failed:
            return 0
        by_key = {point_key(p): p for p in self.points}
        return sum(1 for k, p in by_key.items()
                   if k in done and done[k].get("status") != "ok" and not stale(done[k], p))

    def _run(self):
        merge_parts(self.results)
        todo, done = self.pending()
        total = len({point_key(p) for p in self.points})
        skipped = total - len(todo)
        n_fs = self.failed_skipped(done)
        todo, reused = self._take_reused(todo)
        self._say("sweep: %d points, %d already in %s%s%s, %d%s to run %s"
                  % (total, skipped, shown(self.results),
                     " (%d of them recorded failures, skipped: --retry-failed reruns them)" % n_fs if n_fs else "",
                     "; %d recorded with other input files (the machine, calibration or table file changed "
                     "since) run again" % self.stale_count if self.stale_count else "",
                     len(todo), " (%d more copied from %s)" % (reused, ", ".join(shown(r) for r in self.reuse))
                     if reused else "",
                     self.backend.describe() if self.backend else "with %d job(s)" % self.jobs))
        skipped += reused
        if not todo:
            return {"total": total, "ran": 0, "failed": 0, "skipped": skipped, "reused": reused, "wall_s": 0.0,
                    "failed_skipped": n_fs}
        if self.backend is not None:
            summ = self.backend.run(self, todo, {"total": total, "skipped": skipped, "reused": reused})
            summ["failed_skipped"] = n_fs
            return summ
        w_total = sum(self.weight(p) for p in todo)
        w_done = 0.0
        n_done = n_failed = 0
        t0 = time.time()
        rows_left = {}
        if self.row:
            for p in todo:
                rows_left[self.row(p)] = rows_left.get(self.row(p), 0) + 1

        runner_error = None
        finished = []  # (point, record) from worker threads
        cv = threading.Condition()
        queue = list(todo)
        running = 0

        def worker(p):
            try:
                rec = self._run_one(p)
            except Exception as e:  # the runner's own failure: not a result; must not hang the sweep
                rec = e if isinstance(e, RunnerError) else RunnerError(
                    "the sweep runner failed on %s (%s: %s); this is a bug of radixk_exp, not of the simulation"
                    % (canonical(p), type(e).__name__, e))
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
                    if isinstance(rec, RunnerError):
                        runner_error = runner_error or rec
                        queue[:] = []  # start nothing more; what runs ends below
                        continue
                    if rec is None:
                        continue
                    append_record(self.results, rec)
                    n_done += 1
                    w_done += self.weight(p)
                    if rec["status"] != "ok":
                        n_failed += 1
                    el = time.time() - t0
                    left = el * (w_total - w_done) / w_done if w_done > 0 else None
                    self._say(progress_line(skipped + n_done, total, rec, el, left))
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
                                        "reused": reused, "wall_s": time.time() - t0, "failed_skipped": n_fs}
            raise
        el = time.time() - t0
        summ = {"total": total, "ran": n_done, "failed": n_failed, "skipped": skipped, "reused": reused,
                "wall_s": el, "failed_skipped": n_fs}
        if runner_error is not None:
            self.interrupted_summary = dict(summ, runner_error=str(runner_error))
            self._say("sweep stopped: %d point(s) recorded this time; nothing recorded for the point the runner "
                      "failed on" % n_done)
            raise runner_error
        self._say("sweep done: %d run (%d failed), %d skipped%s, %s"
                  % (n_done, n_failed, skipped,
                     " (%d recorded failures among them: --retry-failed reruns them)" % n_fs if n_fs else "",
                     _fmt_time(el)))
        return summ


def records_for(points, results_path):
    """(point, record) for each point that has a successful record."""
    done = read_results(results_path)
    out = []
    for p in points:
        r = done.get(point_key(p))
        if r is not None and r.get("status") == "ok":
            out.append((p, r))
    return out
