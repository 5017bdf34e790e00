//! The fuzzing loop, replay and minimisation.

use std::backtrace::Backtrace;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::guard;
use crate::inputs::{observe_kind, seeds_of, Kind};
use crate::mutate::{mutate, mutate_text, Rng};
use crate::oracle::{judge, linear_count, Verdict};
use crate::structure::mutate_structured;
use crate::target::{observe_with, Fnv, Observation, Target};

/// The fuzzer's default PRNG seed.
pub const DEFAULT_SEED: u64 = 0x5eed_0ff0_22c0_de00;

/// An input slower than this is reported as a hang; on a machine where the
/// slowest seed takes over a quarter of it, four times that seed's time.
pub const SLOW_LIMIT: Duration = Duration::from_secs(2);

/// An input still running after this long is saved by the watchdog, which then
/// ends the process with status 1 (a running input cannot be interrupted).
pub const HANG_LIMIT: Duration = Duration::from_secs(10);

/// An input whose allocations peak above this (256 MiB) is reported.
pub const ALLOC_LIMIT: usize = 256 << 20;

/// At most this many inputs are kept in the corpus.
pub const MAX_CORPUS: usize = 20_000;

/// What went wrong with an input.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FindingKind {
    /// rovmap-core panicked.
    Panic,
    /// The input took longer than [`SLOW_LIMIT`].
    Hang,
    /// The input made the core allocate more than [`ALLOC_LIMIT`].
    Alloc,
    /// rovmap recovered fewer messages from the recording than the `mcap`
    /// crate's linear reader ([`crate::oracle`]).
    Loss,
}

impl FindingKind {
    /// The file name prefix of its reproducers.
    pub fn name(&self) -> &'static str {
        match self {
            FindingKind::Panic => "panic",
            FindingKind::Hang => "hang",
            FindingKind::Alloc => "alloc",
            FindingKind::Loss => "loss",
        }
    }
}

/// A panic, as the hook saw it.
#[derive(Clone, Debug)]
pub struct PanicInfo {
    /// The panic message.
    pub message: String,
    /// `file:line:column` of the panic.
    pub location: String,
    /// The backtrace, unresolved until [`PanicInfo::frames`] asks.
    pub trace: Option<Arc<Backtrace>>,
}

impl PanicInfo {
    /// The innermost frames of the backtrace outside std and the fuzzer.
    pub fn frames(&self) -> String {
        self.trace.as_ref().map(|t| rovmap_frames(&t.to_string())).unwrap_or_default()
    }
}

/// A problem the fuzzer found.
#[derive(Clone, Debug)]
pub struct Finding {
    /// Panic, hang or oversized allocation.
    pub kind: FindingKind,
    /// What happened: panic message and location, time taken, bytes allocated.
    pub message: String,
    /// Where the reproducer was written (`None` if writing failed).
    pub path: Option<PathBuf>,
    /// Size of the reproducer.
    pub len: usize,
}

/// The outcome of a fuzzing run.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// The PRNG seed.
    pub seed: u64,
    /// Inputs run (seeds included).
    pub executions: u64,
    /// Wall time.
    pub elapsed: Duration,
    /// Seed inputs.
    pub seeds: usize,
    /// Inputs in the corpus at the end (seeds included).
    pub corpus_size: usize,
    /// Distinct observation features seen (see [`Observation::features`]).
    pub features: usize,
    /// Slowest input.
    pub slowest: Duration,
    /// Everything found, one entry per distinct site.
    pub findings: Vec<Finding>,
    /// Executions per input kind.
    pub per_kind: BTreeMap<Kind, u64>,
    /// Corpus size per input kind.
    pub corpus_per_kind: BTreeMap<Kind, usize>,
    /// Recordings the oracle compared, and those in its excluded class.
    pub oracle_compared: u64,
    /// Recordings in the oracle's excluded class (see [`crate::oracle`]).
    pub oracle_excluded: u64,
    /// Recordings whose loss the oracle explains by a known core gap ([`crate::oracle::gap`]).
    pub oracle_known_gaps: u64,
    /// Recording mutations that were structured ([`crate::structure`]).
    pub structured_mutations: u64,
}

impl Report {
    /// Executions per second.
    pub fn execs_per_sec(&self) -> f64 {
        self.executions as f64 / self.elapsed.as_secs_f64().max(1e-9)
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "executions: {}, {:.0} execs/s, corpus: {} ({} seeds), features: {}, slowest: {:.3} s, findings: {}",
            self.executions,
            self.execs_per_sec(),
            self.corpus_size,
            self.seeds,
            self.features,
            self.slowest.as_secs_f64(),
            self.findings.len()
        )?;
        if !self.per_kind.is_empty() {
            let kinds: Vec<String> = self
                .per_kind
                .iter()
                .map(|(k, n)| {
                    format!("{} {n} (corpus {})", k.name(), self.corpus_per_kind.get(k).copied().unwrap_or(0))
                })
                .collect();
            write!(
                f,
                "\n    per target: {}\n    oracle: {} recordings compared, {} in the excluded class, {} losses in known \
                 core gaps; structured mutations: {}",
                kinds.join(", "),
                self.oracle_compared,
                self.oracle_excluded,
                self.oracle_known_gaps,
                self.structured_mutations
            )?;
        }
        Ok(())
    }
}

/// The result of running the target once.
#[derive(Clone, Debug)]
pub struct Exec {
    /// What the target saw, or the panic.
    pub outcome: Result<Observation, PanicInfo>,
    /// Time taken.
    pub elapsed: Duration,
    /// What it allocated.
    pub usage: guard::Usage,
    /// The oracle's verdict (recordings only).
    pub verdict: Option<Verdict>,
}

static LAST_PANIC: Mutex<Option<PanicInfo>> = Mutex::new(None);

/// Replaces the panic hook with one that records the panic silently; returns
/// a guard that restores the previous hook.
pub fn silence_panics() -> impl Drop {
    type Hook = Box<dyn Fn(&panic::PanicHookInfo<'_>) + Sync + Send + 'static>;
    struct Restore(Option<Hook>);
    impl Drop for Restore {
        fn drop(&mut self) {
            if let Some(previous) = self.0.take() {
                panic::set_hook(previous);
            }
        }
    }
    let previous = panic::take_hook();
    panic::set_hook(Box::new(|info| {
        let message = match info.payload().downcast_ref::<&str>() {
            Some(s) => s.to_string(),
            None => info.payload().downcast_ref::<String>().cloned().unwrap_or_else(|| "(non-string payload)".into()),
        };
        let location = info.location().map(|l| format!("{}:{}:{}", l.file(), l.line(), l.column())).unwrap_or_default();
        let trace = Some(Arc::new(Backtrace::force_capture()));
        if let Ok(mut slot) = LAST_PANIC.lock() {
            *slot = Some(PanicInfo { message, location, trace });
        }
    }));
    Restore(Some(previous))
}

/// Runs the recording target on `data` (see [`execute_kind`]).
pub fn execute(data: &[u8], target: Target) -> Exec {
    execute_kind(Kind::Recording, data, target)
}

/// Runs the target of `kind` on `data` under `catch_unwind`, timing it and
/// accounting its allocations; for a recording, then (unaccounted: it is not
/// rovmap's memory) the oracle. Install [`silence_panics`] first to keep
/// panics quiet and get their messages.
pub fn execute_kind(kind: Kind, data: &[u8], target: Target) -> Exec {
    if let Ok(mut slot) = LAST_PANIC.lock() {
        *slot = None;
    }
    let base = guard::arm();
    let start = Instant::now();
    let result = panic::catch_unwind(AssertUnwindSafe(|| match kind {
        Kind::Recording => observe_with(data, target),
        other => observe_kind(other, data),
    }));
    let elapsed = start.elapsed();
    let usage = guard::disarm(base);
    let verdict = match (&result, kind) {
        (Ok(seen), Kind::Recording) if target.oracle => {
            let recovered = seen.recovered.clone().unwrap_or_default();
            match judge(&recovered, &linear_count(data)) {
                Verdict::Known(what) if target.strict_oracle => Some(Verdict::Loss(what)),
                verdict => Some(verdict),
            }
        }
        _ => None,
    };
    let outcome = result.map_err(|payload| {
        let recorded = LAST_PANIC.lock().ok().and_then(|mut s| s.take());
        recorded.unwrap_or_else(|| PanicInfo {
            message: payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default(),
            location: String::new(),
            trace: None,
        })
    });
    Exec { outcome, elapsed, usage, verdict }
}

/// The frames of a backtrace that matter for a report: the three innermost
/// outside std/core/alloc and the panic machinery, then (if not among them)
/// the innermost rovmap-core frame; the fuzzer's own frames end the list.
pub fn rovmap_frames(backtrace: &str) -> String {
    let mut frames = Vec::new();
    let mut lines = backtrace.lines().peekable();
    while let Some(line) = lines.next() {
        let Some((_, symbol)) = line.trim_start().split_once(": ") else { continue };
        let symbol = symbol.trim();
        let at = match lines.peek() {
            Some(next) if next.trim_start().starts_with("at ") => {
                let at = next.trim_start().trim_start_matches("at ").to_string();
                lines.next();
                at
            }
            _ => String::new(),
        };
        if symbol.starts_with("rovmap_fuzz::") || symbol.starts_with("<rovmap_fuzz::") {
            if symbol.contains("guard") || frames.is_empty() {
                continue;
            }
            break;
        }
        let boring = ["std::", "core::", "alloc::", "rust_begin_unwind", "__rust", "<alloc::", "<core::", "<std::"]
            .iter()
            .any(|p| symbol.starts_with(p))
            || symbol.contains("backtrace");
        if boring {
            continue;
        }
        // `~/.cargo/registry/src/index…/binrw-0.15.2/src/x.rs` -> `binrw-0.15.2/src/x.rs`.
        let at = match at.split_once("/registry/src/") {
            Some((_, tail)) => tail.split_once('/').map_or(tail, |(_, t)| t).to_string(),
            None => at.trim_start_matches("./").to_string(),
        };
        let core = symbol.contains("rovmap_core::");
        frames.push((core, if at.is_empty() { symbol.to_string() } else { format!("{symbol} ({at})") }));
    }
    let mut out: Vec<&str> = frames.iter().take(3).map(|(_, f)| f.as_str()).collect();
    if !frames.iter().take(3).any(|(core, _)| *core) {
        if let Some((_, f)) = frames.iter().find(|(core, _)| *core) {
            out.push("...");
            out.push(f);
        }
    }
    out.join(" <- ")
}

/// The site of a frame list for deduplication: innermost frame and innermost
/// rovmap-core frame, without line numbers.
fn site_key(frames: &str) -> String {
    let parts: Vec<&str> = frames.split(" <- ").collect();
    let first = parts.first().copied().unwrap_or("");
    let core = parts.iter().find(|p| p.contains("rovmap_core::")).copied().unwrap_or("");
    strip_digits(&format!("{first}|{core}"))
}

/// The finding an execution amounts to, with a deduplication key (the panic
/// site and message, or the allocation site).
fn classify(exec: &Exec) -> Option<(FindingKind, String)> {
    match &exec.outcome {
        Err(p) => {
            let message = strip_digits(&p.message).chars().take(60).collect::<String>();
            Some((FindingKind::Panic, format!("{}|{message}", p.location)))
        }
        Ok(_) if exec.elapsed > slow_limit() => Some((FindingKind::Hang, "slow".into())),
        Ok(_) if exec.usage.peak > ALLOC_LIMIT => {
            let site = guard::largest_allocation_site().unwrap_or_default();
            Some((FindingKind::Alloc, site_key(site.split_once(" at ").map(|(_, s)| s).unwrap_or(""))))
        }
        Ok(seen) => match &exec.verdict {
            Some(Verdict::Loss(_)) => {
                let r = seen.recovered.clone().unwrap_or_default();
                let how = match (seen.opened, r.indexed) {
                    (false, _) => "not opened",
                    (true, true) => "indexed",
                    (true, false) => "scanned",
                };
                Some((FindingKind::Loss, format!("{how}|read errors: {}", r.read_errors > 0)))
            }
            _ => None,
        },
    }
}

/// The slowest seed's time, in nanoseconds (see [`SLOW_LIMIT`]).
static SLOWEST_SEED_NANOS: AtomicU64 = AtomicU64::new(0);

/// The hang limit in force: [`SLOW_LIMIT`], or four times the slowest seed.
pub fn slow_limit() -> Duration {
    SLOW_LIMIT.max(Duration::from_nanos(SLOWEST_SEED_NANOS.load(Ordering::Relaxed).saturating_mul(4)))
}

/// A one-paragraph description of a finding.
fn describe(exec: &Exec, kind: &FindingKind) -> String {
    match (&exec.outcome, kind) {
        (Err(p), _) => format!("panicked at {}: {}\n    frames: {}", p.location, p.message, p.frames()),
        (Ok(_), FindingKind::Hang) => {
            format!("took {:.2} s (limit {:.2} s)", exec.elapsed.as_secs_f64(), slow_limit().as_secs_f64())
        }
        (Ok(seen), FindingKind::Loss) => {
            let what = match &exec.verdict {
                Some(Verdict::Loss(what)) => what.clone(),
                _ => String::new(),
            };
            let problems: Vec<&str> = seen.problems.iter().map(String::as_str).take(4).collect();
            format!("silent loss: {what}; rovmap's problems: {problems:?}")
        }
        (Ok(_), _) => format!(
            "allocated up to {} MiB at once (largest single allocation {} bytes; limit {} MiB): {}",
            exec.usage.peak >> 20,
            exec.usage.largest,
            ALLOC_LIMIT >> 20,
            guard::largest_allocation_site().unwrap_or_default()
        ),
    }
}

fn strip_digits(s: &str) -> String {
    s.chars().filter(|c| !c.is_ascii_digit()).collect()
}

/// Writes a recording `data` to `dir/<kind>-<hash>.mcap`.
pub fn save(dir: &Path, kind: &str, data: &[u8]) -> std::io::Result<PathBuf> {
    save_input(dir, kind, Kind::Recording, data)
}

/// Writes `data`, an input of `input`, to `dir/<kind>-<hash>.<input's name>`
/// (`.mcap` for recordings, `.profile`, `.onnx`, ... for the other targets).
pub fn save_input(dir: &Path, kind: &str, input: Kind, data: &[u8]) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let path = dir.join(format!("{kind}-{:016x}.{}", Fnv::hash(data), input.name()));
    std::fs::write(&path, data)?;
    Ok(path)
}

/// The input kind a reproducer's file name says (its extension), if any.
pub fn kind_of_path(path: &Path) -> Option<Kind> {
    path.extension().and_then(|e| e.to_str()).and_then(Kind::from_extension)
}

/// A thread that ends the process when the current input runs too long or
/// hits the allocation hard limit: neither can be interrupted in-process.
pub struct Watchdog {
    shared: Arc<Watch>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// The running input, a label for it, and its kind.
type Running = (Arc<Vec<u8>>, String, Kind);

struct Watch {
    /// The running input, if any.
    current: Mutex<Option<Running>>,
    /// Nanoseconds since `epoch` when the current input started; 0 when idle.
    started: AtomicU64,
    stop: AtomicBool,
    epoch: Instant,
    limit: Duration,
    /// Where to save the stuck input (`None`: only report it).
    out_dir: Option<PathBuf>,
    /// The fuzzing thread's CPU clock and its reading when the current
    /// input started (Linux; `None` elsewhere).
    cpu_at_start: Mutex<Option<(PathBuf, u64)>>,
}

/// The calling thread's CPU clock: Linux's `/proc/<pid>/task/<tid>/schedstat`.
fn thread_cpu_clock() -> Option<PathBuf> {
    let task = std::fs::read_link("/proc/thread-self").ok()?;
    Some(Path::new("/proc").join(task).join("schedstat"))
}

/// Nanoseconds the thread of `clock` has run on a CPU.
fn cpu_nanos(clock: &Path) -> Option<u64> {
    std::fs::read_to_string(clock).ok()?.split_whitespace().next()?.parse().ok()
}

impl Watchdog {
    /// Starts watching: an input running longer than `limit`, or hitting the
    /// allocation hard limit, is saved to `out_dir` (if given), reported on
    /// stderr, and the process exits with status 1.
    pub fn start(limit: Duration, out_dir: Option<PathBuf>) -> Watchdog {
        let shared = Arc::new(Watch {
            current: Mutex::new(None),
            started: AtomicU64::new(0),
            stop: AtomicBool::new(false),
            epoch: Instant::now(),
            limit,
            out_dir,
            cpu_at_start: Mutex::new(None),
        });
        let thread = {
            let shared = Arc::clone(&shared);
            std::thread::spawn(move || shared.watch())
        };
        Watchdog { shared, thread: Some(thread) }
    }

    /// Marks the start of `input` (called `label` in reports), a recording.
    pub fn begin(&self, input: &Arc<Vec<u8>>, label: &str) {
        self.begin_kind(input, label, Kind::Recording)
    }

    /// Marks the start of `input` (called `label` in reports), of `kind`.
    pub fn begin_kind(&self, input: &Arc<Vec<u8>>, label: &str, kind: Kind) {
        if let Ok(mut c) = self.shared.current.lock() {
            *c = Some((Arc::clone(input), label.to_string(), kind));
        }
        if let Ok(mut c) = self.shared.cpu_at_start.lock() {
            *c = thread_cpu_clock().and_then(|clock| cpu_nanos(&clock).map(|n| (clock, n)));
        }
        let now = self.shared.epoch.elapsed().as_nanos() as u64;
        self.shared.started.store(now.max(1), Ordering::SeqCst);
    }

    /// Marks the end of the current input.
    pub fn end(&self) {
        self.shared.started.store(0, Ordering::SeqCst);
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Watch {
    /// Whether an input running for `running` (past the limit) is stuck
    /// rather than starved: the test run fuzzes beside the browser tests, and
    /// on two loaded cores an input of 1.5 s took more than 10 s. Stuck: it
    /// has had half the limit on a CPU, or six times the limit has passed
    /// (a thread that blocks runs no CPU).
    fn stuck(&self, running: Duration) -> bool {
        let Some((clock, at_start)) = self.cpu_at_start.lock().ok().and_then(|c| c.clone()) else { return true };
        let Some(now) = cpu_nanos(&clock) else { return true };
        Duration::from_nanos(now.saturating_sub(at_start)) > self.limit / 2 || running > self.limit * 6
    }

    fn watch(&self) {
        guard::exempt_this_thread();
        while !self.stop.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(20));
            let started = self.started.load(Ordering::SeqCst);
            let now = self.epoch.elapsed().as_nanos() as u64;
            let running = Duration::from_nanos(now.saturating_sub(started));
            let (kind, what) = if let Some(size) = guard::over_limit() {
                let site = guard::largest_allocation_site().unwrap_or_default();
                let limit = guard::hard_limit() >> 20;
                ("alloc", format!("asked for {size} more bytes past the {limit} MiB hard limit (or the system refused); largest: {site}"))
            } else if started != 0 && running > self.limit && self.stuck(running) {
                ("hang", format!("is still running after {} s", self.limit.as_secs()))
            } else {
                continue;
            };
            let (input, label, input_kind) = self
                .current
                .lock()
                .ok()
                .and_then(|c| c.clone())
                .unwrap_or_else(|| (Arc::default(), String::new(), Kind::Recording));
            eprintln!("rovmap-fuzz: {kind}: {} input {label} ({} bytes) {what}", input_kind.name(), input.len());
            if let Some(dir) = &self.out_dir {
                match save_input(dir, kind, input_kind, &input) {
                    Ok(p) => eprintln!("rovmap-fuzz: saved to {}", p.display()),
                    Err(e) => eprintln!("rovmap-fuzz: could not save it: {e}"),
                }
            }
            eprintln!("rovmap-fuzz: a running input cannot be interrupted; exiting with status 1");
            std::process::exit(1);
        }
    }
}

/// Fuzzes for `duration` from PRNG seed `seed`, writing reproducers to
/// `out_dir`. Prints one line per finding and progress about every 10 s to
/// stderr. An input that runs past [`HANG_LIMIT`] or past the allocation hard
/// limit is saved and ends the process with status 1.
pub fn fuzz_for(duration: Duration, seed: u64, out_dir: &Path) -> Report {
    fuzz_with(&FuzzOptions { duration, seed, out_dir: out_dir.to_path_buf(), target: Target::default() })
}

/// What [`fuzz_with`] does.
#[derive(Clone, Debug)]
pub struct FuzzOptions {
    /// How long to fuzz.
    pub duration: Duration,
    /// The PRNG seed.
    pub seed: u64,
    /// Where reproducers go.
    pub out_dir: PathBuf,
    /// The parts of the target to run.
    pub target: Target,
}

/// [`fuzz_for`] with every option.
pub fn fuzz_with(options: &FuzzOptions) -> Report {
    let (duration, seed, out_dir, target) = (options.duration, options.seed, options.out_dir.as_path(), options.target);
    let _quiet = silence_panics();
    let epoch = Instant::now();
    let watchdog = Watchdog::start(HANG_LIMIT, Some(out_dir.to_path_buf()));

    let mut rng = Rng::new(seed);
    let mut report = Report { seed, ..Default::default() };
    let mut corpora: BTreeMap<Kind, Vec<Arc<Vec<u8>>>> = BTreeMap::new();
    let mut features = HashSet::new();
    let mut saved: HashMap<(FindingKind, String), usize> = HashMap::new();
    let mut last_progress = Instant::now();

    let mut run = |kind: Kind, input: Arc<Vec<u8>>, report: &mut Report, is_seed: bool| -> Option<Vec<u64>> {
        watchdog.begin_kind(&input, &format!("#{}", report.executions), kind);
        let exec = execute_kind(kind, &input, target);
        watchdog.end();
        if is_seed {
            // The seeds calibrate the hang limit on this machine.
            SLOWEST_SEED_NANOS.fetch_max(exec.elapsed.as_nanos() as u64, Ordering::Relaxed);
        }
        report.executions += 1;
        *report.per_kind.entry(kind).or_default() += 1;
        report.slowest = report.slowest.max(exec.elapsed);
        match &exec.verdict {
            Some(Verdict::Excluded(_)) => {
                report.oracle_compared += 1;
                report.oracle_excluded += 1;
            }
            Some(Verdict::Known(_)) => {
                report.oracle_compared += 1;
                report.oracle_known_gaps += 1;
            }
            Some(_) => report.oracle_compared += 1,
            None => {}
        }
        if let Some((finding_kind, key)) = classify(&exec) {
            let key = format!("{}|{key}", kind.name());
            let index = saved.entry((finding_kind.clone(), key)).or_insert(usize::MAX);
            let known = *index != usize::MAX;
            let smaller = known && report.findings[*index].len > input.len();
            if !known || smaller {
                let path = save_input(out_dir, finding_kind.name(), kind, &input);
                let message = describe(&exec, &finding_kind);
                let finding =
                    Finding { kind: finding_kind, message, path: path.as_ref().ok().cloned(), len: input.len() };
                if known {
                    // Keep only the smallest reproducer of each site.
                    let old = std::mem::replace(&mut report.findings[*index], finding);
                    if let Some(p) = old.path.filter(|p| Some(p) != path.as_ref().ok()) {
                        let _ = std::fs::remove_file(p);
                    }
                } else {
                    eprintln!("rovmap-fuzz: {} ({}): {}", finding.kind.name(), kind.name(), finding.message);
                    match &path {
                        Ok(p) => eprintln!("rovmap-fuzz:   saved {} bytes to {}", input.len(), p.display()),
                        Err(e) => eprintln!("rovmap-fuzz:   could not save the input: {e}"),
                    }
                    *index = report.findings.len();
                    report.findings.push(finding);
                }
            }
        }
        // Features are per kind: the same problem text in two targets is two features.
        let salt = Fnv::hash(kind.name().as_bytes());
        exec.outcome.ok().map(|o| o.features().into_iter().map(|f| f ^ salt).collect())
    };

    let kinds: Vec<Kind> = Kind::ALL.into_iter().filter(|k| target.kinds.contains(k)).collect();
    for &kind in &kinds {
        let corpus = corpora.entry(kind).or_default();
        for data in seeds_of(kind) {
            let input = Arc::new(data);
            features.extend(run(kind, Arc::clone(&input), &mut report, true).into_iter().flatten());
            corpus.push(input);
            report.seeds += 1;
        }
    }
    let total_weight: usize = kinds.iter().map(|k| k.weight()).sum();

    while epoch.elapsed() < duration && total_weight > 0 {
        let mut pick = rng.below(total_weight);
        let kind = *kinds
            .iter()
            .find(|k| {
                let w = k.weight();
                if pick < w {
                    true
                } else {
                    pick -= w;
                    false
                }
            })
            .unwrap_or(&Kind::Recording);
        let corpus = &corpora[&kind];
        // Big inputs (the original recording) are slow: pick them rarely.
        let mut parent = &corpus[rng.below(corpus.len())];
        if parent.len() > 256 << 10 && !rng.one_in(20) {
            parent = &corpus[rng.below(corpus.len())];
        }
        let other = &corpus[rng.below(corpus.len())];
        let mut input = parent.as_ref().clone();
        match kind {
            Kind::Recording if rng.one_in(2) => {
                // Structured: one to four mutations that keep chunks valid, sometimes a byte one on top.
                let mut done = false;
                for _ in 0..1 + rng.below(4) {
                    done |= mutate_structured(&mut rng, &mut input, other);
                }
                if done {
                    report.structured_mutations += 1;
                }
                if !done || rng.one_in(4) {
                    mutate(&mut rng, &mut input, other);
                }
            }
            k if k.is_text() && rng.one_in(2) => {
                for _ in 0..1 + rng.below(3) {
                    mutate_text(&mut rng, &mut input, other);
                }
            }
            _ => mutate(&mut rng, &mut input, other),
        }
        let input = Arc::new(input);
        if let Some(f) = run(kind, Arc::clone(&input), &mut report, false) {
            let mut new = false;
            for f in f {
                new |= features.insert(f);
            }
            let corpus = corpora.entry(kind).or_default();
            if new && corpus.len() < MAX_CORPUS {
                corpus.push(input);
            }
        }
        if last_progress.elapsed() > Duration::from_secs(10) {
            last_progress = Instant::now();
            report.elapsed = epoch.elapsed();
            report.corpus_size = corpora.values().map(Vec::len).sum();
            report.corpus_per_kind = corpora.iter().map(|(k, c)| (*k, c.len())).collect();
            report.features = features.len();
            eprintln!("rovmap-fuzz: {report}");
        }
    }
    drop(watchdog);
    report.elapsed = epoch.elapsed();
    report.corpus_size = corpora.values().map(Vec::len).sum();
    report.corpus_per_kind = corpora.iter().map(|(k, c)| (*k, c.len())).collect();
    report.features = features.len();
    report
}

/// The finding key of an execution, for minimisation.
fn key_of(exec: &Exec) -> Option<(FindingKind, String)> {
    classify(exec)
}

/// [`minimize`] for an input of `kind`.
pub fn minimize_kind(kind: Kind, data: &[u8], budget: Duration, target: Target) -> Vec<u8> {
    shrink(data, budget, &|candidate| key_of(&execute_kind(kind, candidate, target)))
}

/// Shrinks `data` by truncation and deletion of ranges while it still panics
/// (or allocates) at the same site, for at most `budget`. Hangs are not
/// minimised (each attempt would take seconds).
pub fn minimize(data: &[u8], budget: Duration, target: Target) -> Vec<u8> {
    minimize_kind(Kind::Recording, data, budget, target)
}

type KeyFn<'a> = &'a dyn Fn(&[u8]) -> Option<(FindingKind, String)>;

fn shrink(data: &[u8], budget: Duration, key: KeyFn<'_>) -> Vec<u8> {
    let _quiet = silence_panics();
    let start = Instant::now();
    let Some(wanted) = key(data) else { return data.to_vec() };
    if wanted.0 == FindingKind::Hang {
        return data.to_vec();
    }
    let still = |candidate: &[u8]| key(candidate).as_ref() == Some(&wanted);
    let mut best = data.to_vec();
    // Truncation, longest cut first.
    let mut cut = best.len() / 2;
    while cut > 0 && start.elapsed() < budget {
        if best.len() > cut && still(&best[..best.len() - cut]) {
            best.truncate(best.len() - cut);
        } else {
            cut /= 2;
        }
    }
    // Deletion of ranges, halving the range size.
    let mut size = best.len() / 2;
    while size > 0 && start.elapsed() < budget {
        let mut at = 0;
        while at + size <= best.len() && start.elapsed() < budget {
            let mut candidate = best[..at].to_vec();
            candidate.extend_from_slice(&best[at + size..]);
            if still(&candidate) {
                best = candidate;
            } else {
                at += size;
            }
        }
        size /= 2;
    }
    best
}

/// The time [`replay`] gives one file before it ends the process.
pub const REPLAY_LIMIT: Duration = Duration::from_secs(20);

/// The outcome of replaying one file.
#[derive(Clone, Debug)]
pub struct Replayed {
    /// The file.
    pub path: PathBuf,
    /// The panic, if it panicked.
    pub panic: Option<PanicInfo>,
    /// Time taken.
    pub elapsed: Duration,
    /// What it allocated.
    pub usage: guard::Usage,
    /// Where its largest allocation was made, if that went past [`ALLOC_LIMIT`].
    pub alloc_site: Option<String>,
    /// What kind of input it is (by its extension).
    pub kind: Kind,
    /// The oracle's account of a silent loss, if it found one.
    pub loss: Option<String>,
}

/// Runs the whole target on every file of `dir` (sorted by name) whose
/// extension names an input kind (`.mcap`, `.profile`, `.onnx`, ...: see
/// [`Kind::name`]). A file that runs past [`REPLAY_LIMIT`] or the allocation
/// hard limit ends the process with status 1, naming the file.
pub fn replay(dir: &Path) -> std::io::Result<Vec<Replayed>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && kind_of_path(p).is_some())
        .collect();
    paths.sort();
    let _quiet = silence_panics();
    let watchdog = Watchdog::start(REPLAY_LIMIT, None);
    let mut out = Vec::new();
    for path in paths {
        let data = Arc::new(std::fs::read(&path)?);
        let kind = kind_of_path(&path).unwrap_or(Kind::Recording);
        watchdog.begin_kind(&data, &path.display().to_string(), kind);
        let exec = execute_kind(kind, &data, Target::default());
        watchdog.end();
        let alloc_site = (exec.usage.peak > ALLOC_LIMIT).then(guard::largest_allocation_site).flatten();
        let loss = match &exec.verdict {
            Some(Verdict::Loss(what)) => Some(what.clone()),
            _ => None,
        };
        out.push(Replayed {
            path,
            panic: exec.outcome.err(),
            elapsed: exec.elapsed,
            usage: exec.usage,
            alloc_site,
            kind,
            loss,
        });
    }
    Ok(out)
}
