//! `pipetrack bench filters` and `pipetrack bench thresholds`: the smoothing
//! filter and the threshold method of the paper chain, compared on evidence.
//!
//! **Frames.** `--synthetic N` (the default, 200 frames of the standard mix
//! from `--seed`; the same frames as `pipetrack eval`) or image files. A
//! synthetic frame comes with its clean rendering (no sensor noise, snow or
//! JPEG), its visible-pipe mask and its exact pipe; an image file with its
//! row of a `labels.csv` beside it, when it has one.
//!
//! **filters.** For each filter (none, box 5×5, median 3×3 and 5×5,
//! Gaussian 5×5, bilateral d = 5, σ 50/50):
//! * `ms`: the filter on the chain's input (the equalised gray plane), one
//!   thread: per frame the median of `--repeat` runs, scaled to a 640×480
//!   frame by pixel count, then the median over the frames;
//! * `opencv_ms`: the same for OpenCV's call on the same files in the same
//!   run (`bench/opencv_filters.py`, `cv2.setNumThreads(1)`), and `ratio` =
//!   `ms / opencv_ms`;
//! * `psnr_db`, `ssim` (synthetic frames only): the filter applied to the
//!   noisy frame's gray plane, scored against the clean frame's gray plane
//!   ([`pipetrack_eval::quality`]), mean over frames. Equalisation is left
//!   out here: it maps a noisy and a clean histogram differently;
//! * `hit_rate`: hits / pipe frames of the paper chain with this filter
//!   (tolerances of `pipetrack eval`: 3° / 12 px synthetic, 8° / 25 px
//!   photos), and `false_rate` on frames without a pipe.
//!
//! **thresholds.** For Otsu and maximum entropy, on the chain's smoothed
//! plane (equalised, Gaussian 5×5), per frame: the threshold, the
//! intersection over union of the segmentation with the true pipe mask
//! (pixels `> t` or pixels `≤ t`, whichever class matches the pipe better:
//! the pipe may be darker or brighter than the bed), the time of histogram +
//! threshold + binarisation (median of `--repeat` runs, 640×480-scaled)
//! and whether the paper chain with that method hit; then the totals (mean
//! IoU over frames with a visible pipe, median time, hit rate) overall and
//! per difficulty level.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use pipetrack_common::FrameBuf;
use pipetrack_eval::quality::{self, Ssim};
use pipetrack_eval::synthetic::CaseTruth;
use pipetrack_eval::{judge, Outcome, Tolerance};
use pipetrack_vision::kernels::entropy::ThresholdMethod;
use pipetrack_vision::kernels::smooth::{SmoothFilter, Smoother};
use pipetrack_vision::kernels::{color, contrast, threshold};
use pipetrack_vision::paper::PaperParams;
use pipetrack_vision::{Method, PipeDetector, Plane, VisionParams};
use serde::Serialize;

/// Where the frames come from (shared options of both commands).
#[derive(clap::Args)]
pub struct FrameArgs {
    /// Image files (PNG or JPEG) instead of synthetic frames; the truth is
    /// read from a labels.csv beside them when it lists them.
    #[arg(value_name = "IMAGE", conflicts_with = "synthetic")]
    images: Vec<PathBuf>,
    /// Synthetic frames of the standard mix (default 200 when no IMAGE is given).
    #[arg(long, value_name = "N")]
    synthetic: Option<usize>,
    /// Seed of the synthetic set (1: the frames of `pipetrack eval`).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Timed runs per frame; a frame's time is their median.
    #[arg(long, default_value_t = 7)]
    repeat: usize,
    /// Print JSON lines instead of tables.
    #[arg(long)]
    json: bool,
}

/// Options of `pipetrack bench filters`.
#[derive(clap::Args)]
pub struct FiltersArgs {
    #[command(flatten)]
    frames: FrameArgs,
    /// Do not run OpenCV (no python3 / opencv-python-headless at hand).
    #[arg(long)]
    no_opencv: bool,
}

/// Options of `pipetrack bench thresholds`.
#[derive(clap::Args)]
pub struct ThresholdsArgs {
    #[command(flatten)]
    frames: FrameArgs,
}

/// Pixels of the reference frame size, for scaling times.
const PIXELS_640X480: f64 = 640.0 * 480.0;

/// One frame and what is known about it.
struct Case {
    name: String,
    frame: FrameBuf,
    /// Noise-free rendering (synthetic frames).
    clean: Option<FrameBuf>,
    /// Visible-pipe mask (synthetic frames).
    mask: Option<Vec<u8>>,
    /// Pipe truth and group, when known.
    truth: Option<CaseTruth>,
    /// The file OpenCV reads (written for synthetic frames).
    file: PathBuf,
}

/// The frames of `args`, each handed to `each` (synthetic frames are
/// rendered one at a time and written as PNG into `tmp` for OpenCV).
fn for_each_case(args: &FrameArgs, tmp: &Path, mut each: impl FnMut(Case) -> Result<(), String>) -> Result<(), String> {
    if !args.images.is_empty() {
        let mut labels: BTreeMap<PathBuf, Option<Vec<pipetrack_eval::Label>>> = BTreeMap::new();
        for path in &args.images {
            let frame = pipetrack_eval::load_frame(path).map_err(|e| format!("{}: {e}", path.display()))?;
            let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
            let rows = labels
                .entry(dir.clone())
                .or_insert_with(|| pipetrack_eval::read_labels(&dir.join("labels.csv")).ok());
            let file_name = path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default();
            let truth = rows
                .as_ref()
                .and_then(|rows| rows.iter().find(|l| l.file == file_name))
                .map(|l| CaseTruth {
                    pipe: l.pipe_present.then_some((l.angle_deg.unwrap_or(f64::NAN), l.offset_px)),
                    group: if l.pipe_present {
                        "pipe".into()
                    } else {
                        "no pipe".into()
                    },
                    shape: None,
                });
            each(Case {
                name: file_name,
                frame,
                clean: None,
                mask: None,
                truth,
                file: path.clone(),
            })?;
        }
        return Ok(());
    }
    let n = args.synthetic.unwrap_or(200);
    for q in quality::quality_cases(n, args.seed) {
        let file = tmp.join(format!("{}.png", q.name));
        pipetrack_eval::images::save_png(&q.frame, &file)?;
        each(Case {
            name: q.name,
            frame: q.frame,
            clean: Some(q.clean),
            mask: Some(q.mask),
            truth: Some(q.truth),
            file,
        })?;
    }
    Ok(())
}

/// A scratch folder removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Result<Self, String> {
        let dir = std::env::temp_dir().join(format!("pipetrack-bench-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        Ok(TempDir(dir))
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The median of `v` (the upper one for an even count; 0 when empty).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// Median of `repeat` timed runs of `f` after one untimed run, ms.
fn time_ms(repeat: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut t: Vec<f64> = (0..repeat.max(1))
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    median(&mut t)
}

/// The gray plane of a frame (`cv2.COLOR_RGB2GRAY` / `BGR2GRAY` weights).
fn gray_of(frame: &FrameBuf, out: &mut Plane) {
    color::to_gray_frame(&frame.view(), out);
}

/// Difficulty level of a group "level/floor" (the group itself otherwise).
fn level_of(group: &str) -> &str {
    group.split('/').next().unwrap_or(group)
}

/// Sort key of a level: the generator's difficulty order, then by name.
fn level_rank(level: &str) -> (usize, String) {
    let order = pipetrack_capture::synth::Difficulty::ALL;
    let rank = order.iter().position(|d| d.name() == level).unwrap_or(order.len());
    (rank, level.to_string())
}

/// Hit / false-detection counts, overall and per level.
#[derive(Clone, Default)]
struct Tally {
    pipe_frames: usize,
    hits: usize,
    no_pipe_frames: usize,
    false_detections: usize,
    by_level: BTreeMap<String, (usize, usize)>,
    /// Hit or not, per pipe frame in order (for paired comparisons).
    hit_list: Vec<bool>,
}

/// A paired comparison of two detectors' hits on the same pipe frames.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
struct Paired {
    /// Frames this one hit and the other missed.
    gained: usize,
    /// Frames the other hit and this one missed.
    lost: usize,
    /// Two-sided exact sign test (McNemar) on those discordant frames: the
    /// chance of a split at least this uneven if both were equally good.
    p: f64,
}

impl Paired {
    fn of(this: &Tally, other: &Tally) -> Option<Paired> {
        if this.hit_list.len() != other.hit_list.len() || this.hit_list.is_empty() {
            return None;
        }
        let gained = this
            .hit_list
            .iter()
            .zip(&other.hit_list)
            .filter(|(a, b)| **a && !**b)
            .count();
        let lost = this
            .hit_list
            .iter()
            .zip(&other.hit_list)
            .filter(|(a, b)| !**a && **b)
            .count();
        Some(Paired {
            gained,
            lost,
            p: sign_test(gained, lost),
        })
    }
}

/// Two-sided exact binomial (sign) test of `a` against `b` successes out
/// of `a + b` under p = ½: `min(1, 2·P[X ≤ min(a, b)])`.
fn sign_test(a: usize, b: usize) -> f64 {
    let n = a + b;
    if n == 0 {
        return 1.0;
    }
    let k = a.min(b);
    // C(n, i) / 2^n, term by term (n is at most a few thousand frames).
    let mut term = 0.5f64.powi(n as i32);
    let mut tail = term;
    for i in 0..k {
        term *= (n - i) as f64 / (i + 1) as f64;
        tail += term;
    }
    (2.0 * tail).min(1.0)
}

impl Tally {
    fn add(&mut self, truth: &CaseTruth, outcome: Outcome) {
        match truth.pipe {
            Some(_) => {
                self.pipe_frames += 1;
                let hit = matches!(outcome, Outcome::Hit { .. });
                self.hits += usize::from(hit);
                self.hit_list.push(hit);
                let e = self.by_level.entry(level_of(&truth.group).to_string()).or_default();
                e.0 += 1;
                e.1 += usize::from(hit);
            }
            None => {
                self.no_pipe_frames += 1;
                self.false_detections += usize::from(outcome == Outcome::FalseDetection);
            }
        }
    }
    fn hit_rate(&self) -> Option<f64> {
        (self.pipe_frames > 0).then(|| self.hits as f64 / self.pipe_frames as f64)
    }
    fn false_rate(&self) -> Option<f64> {
        (self.no_pipe_frames > 0).then(|| self.false_detections as f64 / self.no_pipe_frames as f64)
    }
    fn level_rates(&self) -> BTreeMap<String, f64> {
        self.by_level
            .iter()
            .map(|(k, &(n, h))| (k.clone(), h as f64 / n as f64))
            .collect()
    }
}

/// The paper chain with `paper` for its parameters.
fn paper_detector(paper: PaperParams) -> PipeDetector {
    PipeDetector::new(&VisionParams {
        method: Method::Paper,
        paper,
        ..Default::default()
    })
}

fn tolerance(args: &FrameArgs) -> Tolerance {
    if args.images.is_empty() {
        Tolerance::SYNTHETIC
    } else {
        Tolerance::REAL
    }
}

fn source_line(args: &FrameArgs, frames: usize) -> String {
    if args.images.is_empty() {
        format!("{frames} synthetic 640×480 frames (seed {})", args.seed)
    } else {
        format!("{frames} image files")
    }
}

// ------------------------------------------------------------- filters ----

/// One row of the filter table.
#[derive(Serialize)]
struct FilterRow {
    /// `none`, `box`, `median`, `gaussian` or `bilateral`.
    filter: &'static str,
    /// Kind and size, e.g. `median 5x5`.
    label: String,
    /// The filter's parameters as the config takes them (null for none).
    params: Option<SmoothFilter>,
    frames: usize,
    ms: f64,
    opencv_ms: Option<f64>,
    ratio: Option<f64>,
    psnr_db: Option<f64>,
    ssim: Option<f64>,
    hit_rate: Option<f64>,
    false_rate: Option<f64>,
    pipe_frames: usize,
    hits: usize,
    hit_rate_by_level: BTreeMap<String, f64>,
    /// Hits against the chain's default filter (Gaussian 5×5), frame by frame.
    vs_default: Option<Paired>,
}

/// Per-filter accumulators.
struct FilterRun {
    filter: Option<SmoothFilter>,
    smoother: Smoother,
    detector: PipeDetector,
    ms: Vec<f64>,
    psnr: Vec<f64>,
    ssim: Vec<f64>,
    tally: Tally,
}

/// Runs `pipetrack bench filters`.
pub fn run_filters(args: &FiltersArgs) -> Result<(), String> {
    let fa = &args.frames;
    let tol = tolerance(fa);
    let mut runs: Vec<FilterRun> = std::iter::once(None)
        .chain(SmoothFilter::BENCH_SET.into_iter().map(Some))
        .map(|filter| FilterRun {
            filter,
            smoother: Smoother::default(),
            detector: paper_detector(PaperParams {
                // "none" is a 1×1 box: the chain without smoothing.
                filter: filter.unwrap_or(SmoothFilter::Box { ksize: 1 }),
                ..Default::default()
            }),
            ms: Vec::new(),
            psnr: Vec::new(),
            ssim: Vec::new(),
            tally: Tally::default(),
        })
        .collect();
    let tmp = TempDir::new("filters")?;
    let (mut gray, mut equalized, mut clean_gray, mut out) =
        (Plane::default(), Plane::default(), Plane::default(), Plane::default());
    let mut ssim = Ssim::default();
    let mut files = Vec::new();
    let mut sizes = Vec::new();
    let bar = crate::detect::progress_bar(fa.synthetic.unwrap_or(fa.images.len().max(200)));
    bar.set_message("filters");
    for_each_case(fa, &tmp.0, |case| {
        gray_of(&case.frame, &mut gray);
        contrast::equalize_hist(&gray, &mut equalized);
        let scale = PIXELS_640X480 / (gray.width() * gray.height()) as f64;
        if let Some(clean) = &case.clean {
            gray_of(clean, &mut clean_gray);
        }
        for run in runs.iter_mut() {
            if let Some(f) = run.filter {
                let (sm, eq, o) = (&mut run.smoother, &equalized, &mut out);
                run.ms.push(time_ms(fa.repeat, || sm.apply(&f, eq, o)) * scale);
            }
            if case.clean.is_some() {
                match run.filter {
                    Some(f) => run.smoother.apply(&f, &gray, &mut out),
                    None => out.clone_from(&gray),
                }
                run.psnr.push(quality::psnr(&out, &clean_gray));
                run.ssim.push(ssim.compute(&out, &clean_gray));
            }
            if let Some(truth) = &case.truth {
                let det = run.detector.detect(&case.frame.view(), None);
                run.tally.add(truth, judge(&det, truth.pipe, tol));
            }
        }
        files.push(case.file);
        sizes.push(scale);
        bar.inc(1);
        Ok(())
    })?;
    bar.finish_and_clear();
    let frames = files.len();
    if frames == 0 {
        return Err("no frames".into());
    }
    let opencv = if args.no_opencv {
        None
    } else {
        eprintln!("timing OpenCV on the same {frames} files …");
        let filters: Vec<SmoothFilter> = runs.iter().filter_map(|r| r.filter).collect();
        let per_file = run_opencv_filters(&files, &filters, fa.repeat)?;
        // Per filter: the median over files of the 640×480-scaled times.
        Some(
            (0..filters.len())
                .map(|k| {
                    let mut v: Vec<f64> = per_file.iter().zip(&sizes).map(|(ms, s)| ms[k] * s).collect();
                    median(&mut v)
                })
                .collect::<Vec<f64>>(),
        )
    };
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let default_filter = PaperParams::default().filter;
    let default_tally: Option<Tally> = runs
        .iter()
        .find(|r| r.filter == Some(default_filter))
        .map(|r| r.tally.clone());
    let mut rows = Vec::new();
    let mut k = 0;
    for run in &mut runs {
        let ms = median(&mut run.ms);
        let cv = match (run.filter, &opencv) {
            (Some(_), Some(cv)) => {
                k += 1;
                Some(cv[k - 1])
            }
            _ => None,
        };
        rows.push(FilterRow {
            filter: run.filter.map_or("none", |f| f.name()),
            label: run.filter.map_or("none".into(), |f| f.label()),
            params: run.filter,
            frames,
            ms,
            opencv_ms: cv,
            ratio: cv.map(|c| ms / c),
            psnr_db: mean(&run.psnr),
            ssim: mean(&run.ssim),
            hit_rate: run.tally.hit_rate(),
            false_rate: run.tally.false_rate(),
            pipe_frames: run.tally.pipe_frames,
            hits: run.tally.hits,
            hit_rate_by_level: run.tally.level_rates(),
            vs_default: default_tally.as_ref().and_then(|d| Paired::of(&run.tally, d)),
        });
    }
    if fa.json {
        for r in &rows {
            println!("{}", serde_json::to_string(r).map_err(|e| e.to_string())?);
        }
        return Ok(());
    }
    println!(
        "{}, {} runs each, one thread; ms per 640×480 frame (medians); quality of the filtered noisy gray frame against the clean one (means)",
        source_line(fa, frames),
        fa.repeat
    );
    let opt = |v: Option<f64>, prec: usize| v.map_or("-".to_string(), |x| format!("{x:.prec$}"));
    println!(
        "{:<22} {:>9} {:>9} {:>6} {:>8} {:>7} {:>9} {:>8}  vs gaussian 5x5 (+/−, p)",
        "filter", "ms", "OpenCV", "ratio", "PSNR dB", "SSIM", "hit rate", "false"
    );
    for r in &rows {
        println!(
            "{:<22} {:>9} {:>9} {:>6} {:>8} {:>7} {:>9} {:>8}  {}",
            r.label,
            if r.params.is_some() {
                format!("{:.4}", r.ms)
            } else {
                "-".into()
            },
            opt(r.opencv_ms, 4),
            r.ratio.map_or("-".into(), |x| format!("{x:.2}×")),
            opt(r.psnr_db, 2),
            opt(r.ssim, 4),
            r.hit_rate.map_or("-".into(), |h| format!("{:.1}%", 100.0 * h)),
            r.false_rate.map_or("-".into(), |h| format!("{:.1}%", 100.0 * h)),
            r.vs_default
                .map_or("-".into(), |v| format!("+{} −{} p={:.3}", v.gained, v.lost, v.p)),
        );
    }
    let mut levels: Vec<String> = rows
        .iter()
        .flat_map(|r| r.hit_rate_by_level.keys().cloned())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    levels.sort_by_key(|l| level_rank(l));
    if levels.len() > 1 {
        println!("\nhit rate by level");
        print!("{:<22}", "filter");
        for l in &levels {
            print!(" {:>9}", l);
        }
        println!();
        for r in &rows {
            print!("{:<22}", r.label);
            for l in &levels {
                print!(
                    " {:>9}",
                    r.hit_rate_by_level
                        .get(l)
                        .map_or("-".into(), |h| format!("{:.1}%", 100.0 * h))
                );
            }
            println!();
        }
    }
    Ok(())
}

/// Where `bench/opencv_filters.py` is: `$PIPETRACK_OPENCV_FILTERS`, else
/// beside the workspace root.
fn opencv_script() -> PathBuf {
    if let Ok(p) = std::env::var("PIPETRACK_OPENCV_FILTERS") {
        return PathBuf::from(p);
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../bench/opencv_filters.py")
}

/// Runs the OpenCV timing script on `files` for `filters`: per file, the
/// median ms of each filter (in the given order).
fn run_opencv_filters(files: &[PathBuf], filters: &[SmoothFilter], repeat: usize) -> Result<Vec<Vec<f64>>, String> {
    let script = opencv_script();
    if !script.exists() {
        return Err(format!(
            "OpenCV timing script not found at {} (set PIPETRACK_OPENCV_FILTERS, or pass --no-opencv)",
            script.display()
        ));
    }
    let spec = serde_json::to_string(filters).map_err(|e| e.to_string())?;
    let out = Command::new("python3")
        .arg(&script)
        .args([
            "--repeat",
            &repeat.max(1).to_string(),
            "--threads",
            "1",
            "--filters",
            &spec,
        ])
        .args(files)
        .output()
        .map_err(|e| format!("cannot run python3: {e} (or pass --no-opencv)"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let hint = if err.contains("No module named") {
            " (install it with: pip install opencv-python-headless numpy, or pass --no-opencv)"
        } else {
            ""
        };
        return Err(format!("OpenCV timing failed{hint}: {}", err.trim()));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut rows = Vec::new();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let v: serde_json::Value =
            serde_json::from_str(line).map_err(|e| format!("bad OpenCV output {line:?}: {e}"))?;
        if let Some(e) = v.get("error") {
            return Err(format!("OpenCV: {}: {e}", v["file"]));
        }
        let ms: Vec<f64> = v["ms"]
            .as_array()
            .map(|a| a.iter().filter_map(|x| x.as_f64()).collect())
            .unwrap_or_default();
        if ms.len() != filters.len() {
            return Err(format!("OpenCV output {line:?}: expected {} times", filters.len()));
        }
        rows.push(ms);
    }
    if rows.len() != files.len() {
        return Err(format!("OpenCV timed {} of {} files", rows.len(), files.len()));
    }
    Ok(rows)
}

// ---------------------------------------------------------- thresholds ----

/// One frame × method of the threshold table.
#[derive(Serialize)]
struct ThresholdFrame<'a> {
    kind: &'static str,
    frame: &'a str,
    group: &'a str,
    method: &'static str,
    threshold: u8,
    /// IoU with the pipe mask (null: no mask, or no visible pipe).
    iou: Option<f64>,
    /// Which class matched the pipe: "above" (> t) or "below" (≤ t).
    pipe_class: Option<&'static str>,
    ms: f64,
    hit: Option<bool>,
}

/// Totals of one method, overall (`group` "all") or per level.
#[derive(Serialize)]
struct ThresholdTotal {
    kind: &'static str,
    method: &'static str,
    group: String,
    frames: usize,
    mean_threshold: f64,
    /// Mean IoU over the frames with a visible pipe.
    iou: Option<f64>,
    iou_frames: usize,
    /// Median time, ms per 640×480 frame.
    ms: f64,
    hit_rate: Option<f64>,
    false_rate: Option<f64>,
    pipe_frames: usize,
    hits: usize,
    /// Hits against Otsu's (the chain's default), frame by frame.
    vs_otsu: Option<Paired>,
}

/// IoU of `binary > 0` (or its complement, whichever is larger) with
/// `mask = 1`; `None` when the mask is empty.
fn best_iou(binary: &Plane, mask: &[u8]) -> Option<(f64, &'static str)> {
    let (mut inter, mut fg, mut m) = (0u64, 0u64, 0u64);
    for (&b, &k) in binary.data().iter().zip(mask) {
        let (b, k) = (u64::from(b > 0), u64::from(k > 0));
        inter += b & k;
        fg += b;
        m += k;
    }
    if m == 0 {
        return None;
    }
    let n = binary.data().len() as u64;
    let above = inter as f64 / (fg + m - inter) as f64;
    // Complement: |¬B ∩ M| = m − inter, |¬B ∪ M| = (n − fg) + inter.
    let below = (m - inter) as f64 / ((n - fg) + inter) as f64;
    Some(if above >= below {
        (above, "above")
    } else {
        (below, "below")
    })
}

/// Runs `pipetrack bench thresholds`.
pub fn run_thresholds(args: &ThresholdsArgs) -> Result<(), String> {
    let fa = &args.frames;
    let tol = tolerance(fa);
    let methods = ThresholdMethod::ALL;
    let mut detectors: Vec<PipeDetector> = methods
        .iter()
        .map(|&m| {
            paper_detector(PaperParams {
                threshold: m,
                ..Default::default()
            })
        })
        .collect();
    let chain = PaperParams::default();
    let mut smoother = Smoother::default();
    let tmp = TempDir::new("thresholds")?;
    let (mut gray, mut equalized, mut blurred, mut binary) =
        (Plane::default(), Plane::default(), Plane::default(), Plane::default());
    // Per method: every frame's (name, group, threshold, iou, ms, outcome).
    type Rec = (String, String, u8, Option<f64>, f64, Option<(CaseTruth, Outcome)>);
    let mut recs: Vec<Vec<Rec>> = vec![Vec::new(); methods.len()];
    let bar = crate::detect::progress_bar(fa.synthetic.unwrap_or(fa.images.len().max(200)));
    bar.set_message("thresholds");
    let mut lines = Vec::new();
    for_each_case(fa, &tmp.0, |case| {
        gray_of(&case.frame, &mut gray);
        contrast::equalize_hist(&gray, &mut equalized);
        smoother.apply(&chain.filter, &equalized, &mut blurred);
        let scale = PIXELS_640X480 / (gray.width() * gray.height()) as f64;
        let group = case.truth.as_ref().map_or("-".to_string(), |t| t.group.clone());
        for (k, &m) in methods.iter().enumerate() {
            let mut t = 0;
            let ms = time_ms(fa.repeat, || {
                t = m.threshold(&blurred);
                threshold::binarize(&blurred, t, &mut binary);
            }) * scale;
            let iou = case.mask.as_deref().and_then(|mask| best_iou(&binary, mask));
            let outcome = case.truth.as_ref().map(|truth| {
                let det = detectors[k].detect(&case.frame.view(), None);
                (truth.clone(), judge(&det, truth.pipe, tol))
            });
            let hit = outcome
                .as_ref()
                .and_then(|(tr, o)| tr.pipe.map(|_| matches!(o, Outcome::Hit { .. })));
            let line = ThresholdFrame {
                kind: "frame",
                frame: &case.name,
                group: &group,
                method: m.name(),
                threshold: t,
                iou: iou.map(|v| v.0),
                pipe_class: iou.map(|v| v.1),
                ms,
                hit,
            };
            lines.push(serde_json::to_string(&line).map_err(|e| e.to_string())?);
            recs[k].push((case.name.clone(), group.clone(), t, iou.map(|v| v.0), ms, outcome));
        }
        bar.inc(1);
        Ok(())
    })?;
    bar.finish_and_clear();
    let frames = recs[0].len();
    if frames == 0 {
        return Err("no frames".into());
    }
    // Totals, overall and per level.
    let mut groups: Vec<String> = vec!["all".into()];
    let mut levels: Vec<String> = recs[0].iter().map(|r| level_of(&r.1).to_string()).collect();
    levels.sort_by_key(|l| level_rank(l));
    levels.dedup();
    if levels.len() > 1 {
        groups.extend(levels);
    }
    let mut totals = Vec::new();
    for (k, &m) in methods.iter().enumerate() {
        for g in &groups {
            let in_group = |r: &&Rec| g == "all" || level_of(&r.1) == g;
            let tally_of = |recs: &[Rec]| {
                let mut tally = Tally::default();
                for r in recs.iter().filter(in_group) {
                    if let Some((tr, o)) = &r.5 {
                        tally.add(tr, *o);
                    }
                }
                tally
            };
            let tally = tally_of(&recs[k]);
            let sel: Vec<&Rec> = recs[k].iter().filter(in_group).collect();
            let ious: Vec<f64> = sel.iter().filter_map(|r| r.3).collect();
            let mut ms: Vec<f64> = sel.iter().map(|r| r.4).collect();
            totals.push(ThresholdTotal {
                kind: "total",
                method: m.name(),
                group: g.clone(),
                frames: sel.len(),
                mean_threshold: sel.iter().map(|r| f64::from(r.2)).sum::<f64>() / sel.len().max(1) as f64,
                iou: (!ious.is_empty()).then(|| ious.iter().sum::<f64>() / ious.len() as f64),
                iou_frames: ious.len(),
                ms: median(&mut ms),
                hit_rate: tally.hit_rate(),
                false_rate: tally.false_rate(),
                pipe_frames: tally.pipe_frames,
                hits: tally.hits,
                vs_otsu: Paired::of(&tally, &tally_of(&recs[0])),
            });
        }
    }
    if fa.json {
        for l in &lines {
            println!("{l}");
        }
        for t in &totals {
            println!("{}", serde_json::to_string(t).map_err(|e| e.to_string())?);
        }
        return Ok(());
    }
    let opt = |v: Option<f64>, prec: usize| v.map_or("-".to_string(), |x| format!("{x:.prec$}"));
    let hit = |o: &Option<(CaseTruth, Outcome)>| match o {
        Some((tr, o)) if tr.pipe.is_some() => {
            if matches!(o, Outcome::Hit { .. }) {
                "hit"
            } else {
                "miss"
            }
        }
        Some(_) => "no pipe",
        None => "-",
    };
    println!(
        "{}, {} runs each, one thread; per frame:",
        source_line(fa, frames),
        fa.repeat
    );
    println!(
        "{:<34} {:<28} {:>4} {:>6} {:>8} {:>7} {:>4} {:>6} {:>8} {:>7}",
        "frame", "group", "otsu", "IoU", "ms", "hit", "ment", "IoU", "ms", "hit"
    );
    for (a, b) in recs[0].iter().zip(&recs[1]) {
        println!(
            "{:<34} {:<28} {:>4} {:>6} {:>8.4} {:>7} {:>4} {:>6} {:>8.4} {:>7}",
            a.0,
            a.1,
            a.2,
            opt(a.3, 3),
            a.4,
            hit(&a.5),
            b.2,
            opt(b.3, 3),
            b.4,
            hit(&b.5)
        );
    }
    println!("\ntotals (IoU: mean over frames with a visible pipe; ms: median per 640×480 frame)");
    println!(
        "{:<12} {:<10} {:>6} {:>7} {:>7} {:>8} {:>9} {:>8}  vs otsu (+/−, p)",
        "method", "group", "frames", "mean t", "IoU", "ms", "hit rate", "false"
    );
    for t in &totals {
        println!(
            "{:<12} {:<10} {:>6} {:>7.1} {:>7} {:>8.4} {:>9} {:>8}  {}",
            t.method,
            t.group,
            t.frames,
            t.mean_threshold,
            opt(t.iou, 3),
            t.ms,
            t.hit_rate.map_or("-".into(), |h| format!("{:.1}%", 100.0 * h)),
            t.false_rate.map_or("-".into(), |h| format!("{:.1}%", 100.0 * h)),
            t.vs_otsu
                .map_or("-".into(), |v| format!("+{} −{} p={:.3}", v.gained, v.lost, v.p)),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_takes_the_better_class() {
        // 4×1: mask on the first two pixels.
        let mask = [1u8, 1, 0, 0];
        let exact = Plane::from_vec(4, 1, vec![255, 255, 0, 0]).unwrap();
        assert_eq!(best_iou(&exact, &mask), Some((1.0, "above")));
        let inverse = Plane::from_vec(4, 1, vec![0, 0, 255, 255]).unwrap();
        assert_eq!(best_iou(&inverse, &mask), Some((1.0, "below")));
        let half = Plane::from_vec(4, 1, vec![255, 0, 0, 0]).unwrap();
        assert_eq!(best_iou(&half, &mask), Some((0.5, "above")));
        assert_eq!(best_iou(&exact, &[0, 0, 0, 0]), None);
    }

    #[test]
    fn sign_test_matches_the_binomial() {
        assert_eq!(sign_test(0, 0), 1.0);
        assert_eq!(sign_test(3, 3), 1.0);
        // 0 of 5 against 5 of 5: 2 · (1/32).
        assert!((sign_test(5, 0) - 0.0625).abs() < 1e-15);
        // 1 vs 9: 2 · (1 + 10) / 1024.
        assert!((sign_test(1, 9) - 22.0 / 1024.0).abs() < 1e-15);
        assert_eq!(sign_test(9, 1), sign_test(1, 9));
    }

    #[test]
    fn levels_and_medians() {
        assert_eq!(level_of("hard/rocks"), "hard");
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut []), 0.0);
    }
}
