//! Memory bounds, measured: a counting allocator records the peak of live bytes
//! on the thread that asks for it (other tests' threads are not counted), and a
//! test asserts the peak of one library call.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// `System`, plus per-thread live/peak byte counts while a thread has opted in.
struct Counting;

thread_local! {
    /// (tracking, live bytes, peak live bytes) of this thread.
    static USE: Cell<(bool, usize, usize)> = const { Cell::new((false, 0, 0)) };
}

fn note(grow: usize, shrink: usize) {
    let _ = USE.try_with(|u| {
        let (on, live, peak) = u.get();
        if on {
            // Freeing memory allocated before tracking began must not underflow.
            let live = (live + grow).saturating_sub(shrink);
            u.set((on, live, peak.max(live)));
        }
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note(l.size(), 0);
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        note(l.size(), 0);
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        note(0, l.size());
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        note(new, l.size());
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

/// The result of `f` and the peak of bytes it held live at once (on this thread).
fn peak_bytes<T>(f: impl FnOnce() -> T) -> (T, usize) {
    USE.with(|u| u.set((true, 0, 0)));
    let out = f();
    let peak = USE.with(|u| {
        let p = u.get().2;
        u.set((false, 0, 0));
        p
    });
    (out, peak)
}

#[test]
fn a_sweep_at_the_limit_is_checked_one_setting_at_a_time() {
    use vfmbench::sweep::{load, MAX_SETTINGS};
    let tmp = tempfile::tempdir().unwrap();
    let p = |n: &str| tmp.path().join(n);
    std::fs::write(p("base.yaml"), "name: base\nflights: {count: 5, samples: 50}\nmodels:\n  - model: knn\n  - model: random_forest\n").unwrap();
    // 10 × 10 × 10 × 10 = the limit: every setting is built and validated by `load`.
    let ten = "[1, 2, 3, 4, 5, 6, 7, 8, 9, 10]";
    let grid = format!("  models.0.n_neighbors: {ten}\n  camera.min_side_px: {ten}\n  flights.count: {ten}\n  world.boxes: {ten}\n");
    std::fs::write(p("at.yaml"), format!("name: at\nbase: base.yaml\ngrid:\n{grid}")).unwrap();
    let (sweep, peak) = peak_bytes(|| load(&p("at.yaml")).unwrap());
    assert_eq!(sweep.settings.len(), MAX_SETTINGS);
    // One validated setting (an experiment with its models) is a few kB; all 10,000
    // held at once were tens of MB. The bound leaves room for the parser's buffers.
    let (one, one_peak) = peak_bytes(|| sweep.settings.get(MAX_SETTINGS - 1).unwrap());
    assert_eq!(one.values.len(), 4);
    assert!(peak < 1 << 20, "peak {peak} bytes while checking {MAX_SETTINGS} settings (one setting peaks at {one_peak})");
    assert!(peak < 50 * one_peak.max(1), "checking them all costs about as much as building one: {peak} vs {one_peak}");
}

#[test]
fn a_decompression_bomb_is_refused_without_allocating_its_pixels() {
    let tmp = tempfile::tempdir().unwrap();
    let bomb = tmp.path().join("bomb.png");
    std::fs::write(&bomb, crate::cli::claimed_png(100_000, 100_000)).unwrap();
    // Refused from its header by the default --max-pixels: nothing near the
    // 10 GB its pixels would take is allocated.
    let args = ["vfmbench", "detect", bomb.to_str().unwrap()].map(std::ffi::OsString::from);
    let (res, peak) = peak_bytes(|| vfmbench::cli::main(args));
    let e = res.unwrap_err().to_string();
    assert!(e.contains("1 of 1 image(s) could not be read or were refused"), "{e}");
    assert!(peak < 1 << 20, "peak {peak} bytes for a 10-gigapixel header");
}
