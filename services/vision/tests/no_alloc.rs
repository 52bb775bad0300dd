//! The detectors allocate nothing per frame once warmed up: a counting
//! global allocator watches the steady-state calls.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use pipetrack_capture::synth;
use pipetrack_common::SearchHint;
use pipetrack_vision::{Method, PipeDetector, VisionParams};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The generator's standard set of 12 frames (every difficulty) for `seed`,
/// then its first frame again with uniform noise of ±40 grey levels added
/// (seeded), whose projections are noisy enough for the robust detector's
/// harder smoothing (`noisy_plane`): passes switch between the two kernels.
fn frames(seed: u64) -> Vec<pipetrack_common::FrameBuf> {
    let mut frames: Vec<_> = synth::standard_set(12, seed)
        .iter()
        .map(|spec| {
            let mut f = synth::SynthFrame::new(640, 480);
            synth::render(spec, &mut f);
            f.frame
        })
        .collect();
    let first = frames[0].view();
    let mut state = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let data = first
        .data()
        .iter()
        .map(|&v| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let n = ((state >> 33) % 81) as i32 - 40;
            (v as i32 + n).clamp(0, 255) as u8
        })
        .collect();
    let meta = first.meta();
    let noisy = pipetrack_common::FrameBuf::from_vec(meta.width, meta.height, meta.format, data).unwrap();
    frames.push(noisy);
    frames
}

#[test]
fn detectors_do_not_allocate_in_steady_state() {
    // Frames of every difficulty (rendered before counting starts).
    let frames = frames(5);
    let hint = SearchHint {
        valid: true,
        angle_deg: 0.0,
        offset_px: 0.0,
        width_px: 60.0,
        angle_tol_deg: 10.0,
        offset_tol_px: 60.0,
    };
    for (method, threads) in [(Method::Robust, 1), (Method::Robust, 2), (Method::Paper, 1)] {
        let mut det = PipeDetector::new(&VisionParams {
            method,
            threads,
            ..Default::default()
        });
        // Warm-up: buffers grow to their working size.
        for _ in 0..2 {
            for f in &frames {
                det.detect(&f.view(), None);
                det.detect(&f.view(), Some(&hint));
            }
        }
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        let mut found = 0;
        for f in &frames {
            found += det.detect(&f.view(), None).found as usize;
            found += det.detect(&f.view(), Some(&hint)).found as usize;
        }
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(
            after - before,
            0,
            "{method:?} on {threads} thread(s): {} allocations in {} steady-state frames",
            after - before,
            2 * frames.len()
        );
        // The frames were really processed (something was found in some of them).
        assert!(found > 0, "{method:?} found nothing");
    }
}

#[test]
fn one_and_two_threads_give_the_same_detections() {
    let frames = frames(9);
    let mut one = PipeDetector::new(&VisionParams {
        threads: 1,
        ..Default::default()
    });
    let mut two = PipeDetector::new(&VisionParams {
        threads: 2,
        ..Default::default()
    });
    let mut found = 0;
    for f in &frames {
        let (mut a, mut b) = (one.detect(&f.view(), None), two.detect(&f.view(), None));
        // Timings differ run to run; everything else must not.
        a.timings = Default::default();
        b.timings = Default::default();
        assert_eq!(a, b, "frame {}", f.meta.seq);
        found += usize::from(a.found);
    }
    assert!(found > 0, "nothing found: the comparison says nothing");
}
