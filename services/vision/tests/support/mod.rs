//! What the kernel reference tests share: a per-thread allocation counter
//! (installed as the test binary's global allocator) and the reference
//! data's folders and manifests (`tests/reference/<family>/manifest.json`,
//! made once with OpenCV 5.1.0).
//!
//! Each test binary uses only part of it.
#![allow(dead_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};

use serde_json::Value;

/// Counts this thread's allocations, so that parallel tests don't interfere.
pub struct CountingAlloc;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// Allocations made by `f` on this thread.
pub fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCS.with(|c| c.get());
    f();
    ALLOCS.with(|c| c.get()) - before
}

/// `tests/reference/<family>`.
pub fn reference_dir(family: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/reference")
        .join(family)
}

/// The family's `manifest.json`, checked to come from OpenCV 5.1.0.
pub fn manifest(family: &str) -> Value {
    let text = std::fs::read_to_string(reference_dir(family).join("manifest.json")).expect("manifest.json");
    let m: Value = serde_json::from_str(&text).expect("manifest JSON");
    assert_eq!(m["opencv_version"], "5.1.0");
    m
}
