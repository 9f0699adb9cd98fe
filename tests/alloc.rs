//! No heap allocation per communication point: neither in the master (cosim, fmu, the fmi crate)
//! nor inside the FMUs, and none in the real-time pacing loop.
//!
//! Two counters, both per thread and switched on only around the measured calls:
//!
//! * `rust`: a `#[global_allocator]` wrapping `std::alloc::System`. It sees every allocation of
//!   this binary's Rust code (the master, the `fmi` crate, libloading), but NOT those of the FMUs:
//!   each FMU is a Rust cdylib with its own std and its own allocator, which calls `malloc`.
//! * `c`: `malloc`, `calloc`, `realloc`, `memalign`, `aligned_alloc` and `posix_memalign`
//!   defined in this executable (forwarding to glibc's `__libc_*` entry points). The executable
//!   is first in the dynamic linker's global lookup scope, and the FMU libraries are dlopen'ed
//!   without RTLD_DEEPBIND, so their `malloc` calls (and glibc's own internal ones) bind to these:
//!   this counts every heap allocation made in the process on this thread, FMUs included (`rust`
//!   allocations reach it too, through `System`).
//!
//! The test proves the interposition works before relying on it (`fmi2SetString` on a structure
//! instance must show an allocation made inside the FMU: `c > rust`), so a build that stops
//! interposing (static linking, DEEPBIND, another libc) fails instead of passing vacuously.
//! As a third, independent check, glibc's `mallinfo2()` in-use bytes must not grow over the
//! measured steps (that catches accumulation even without interposition; a malloc/free pair
//! within a step nets to zero there, which is why the call counters are the main check).
//!
//! On failure the message gives allocations per step and a backtrace of the first allocation
//! inside the measured window (captured with counting off, resolved afterwards).
//!
//! Needs the packaged FMUs (`dist/`, `MARTHS_DIST` overrides): `cargo build --release --workspace
//! && target/release/marths package`. Linux + glibc only.
#![cfg(all(target_os = "linux", target_env = "gnu"))]
#![allow(clippy::missing_safety_doc)]

mod common;

use common::dist;
use marths::benchmark::run::{RunSpec, apply_spec, system_options};
use marths::engine::cosim::System;
use marths::engine::fmu::{Fmu, Value};
use marths::engine::ssp::SystemDescription;
use std::alloc::{GlobalAlloc, Layout};
use std::cell::Cell;
use std::ffi::c_void;
use std::sync::Mutex;

use marths::engine::pacing as realtime;

const WARMUP_STEPS: usize = 300;
const MEASURED_STEPS: usize = 2000;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static RUST_ALLOCS: Cell<u64> = const { Cell::new(0) };
    static C_ALLOCS: Cell<u64> = const { Cell::new(0) };
    /// Capture a backtrace of the first counted allocation (in the step test only).
    static CAPTURE: Cell<bool> = const { Cell::new(false) };
}

/// Backtraces of the first allocations seen by `c` while capturing (unresolved until printed).
static SITES: Mutex<Vec<std::backtrace::Backtrace>> = Mutex::new(Vec::new());
const MAX_SITES: usize = 64;

/// The tests run one at a time: `mallinfo2()` is process-wide, and the paced loop must not share
/// the two cores with another test.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn counting() -> bool {
    COUNTING.try_with(|c| c.get()).unwrap_or(false)
}

fn bump_rust() {
    if counting() {
        let _ = RUST_ALLOCS.try_with(|n| n.set(n.get() + 1));
    }
}

fn bump_c() {
    if counting() {
        let _ = C_ALLOCS.try_with(|n| n.set(n.get() + 1));
        // Capture where, for the first few, with counting off (the capture allocates).
        let _ = COUNTING.try_with(|c| c.set(false));
        if CAPTURE.try_with(|c| c.get()).unwrap_or(false)
            && let Ok(mut sites) = SITES.try_lock()
            && sites.len() < MAX_SITES
        {
            sites.push(std::backtrace::Backtrace::force_capture());
        }
        let _ = COUNTING.try_with(|c| c.set(true));
    }
}

struct CountingAllocator;

// SAFETY: every method forwards to `System` with the caller's arguments unchanged, so the
// allocator keeps `System`'s guarantees; counting touches thread-locals only and never allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump_rust();
        // SAFETY: the caller keeps `GlobalAlloc::alloc`'s contract, which is `System`'s.
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump_rust();
        // SAFETY: the caller keeps `GlobalAlloc::alloc_zeroed`'s contract, which is `System`'s.
        unsafe { std::alloc::System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump_rust();
        // SAFETY: the caller keeps `GlobalAlloc::realloc`'s contract, which is `System`'s.
        unsafe { std::alloc::System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller keeps `GlobalAlloc::dealloc`'s contract, which is `System`'s.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

// ---- process-wide malloc interposition (glibc) ----
// Safety (all of them): the C contracts of the functions they replace; each forwards to glibc's
// implementation of the same function.

#[repr(C)]
#[derive(Debug, Clone, Copy)]
struct Mallinfo2 {
    arena: usize,
    ordblks: usize,
    smblks: usize,
    hblks: usize,
    hblkhd: usize,
    usmblks: usize,
    fsmblks: usize,
    uordblks: usize,
    fordblks: usize,
    keepcost: usize,
}

unsafe extern "C" {
    fn __libc_malloc(size: usize) -> *mut c_void;
    fn __libc_calloc(n: usize, size: usize) -> *mut c_void;
    fn __libc_realloc(ptr: *mut c_void, size: usize) -> *mut c_void;
    fn __libc_memalign(align: usize, size: usize) -> *mut c_void;
    fn mallinfo2() -> Mallinfo2;
}

/// C `malloc`, interposed for the whole process: counts the call (see `bump_c`), then returns
/// glibc's `__libc_malloc(size)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn malloc(size: usize) -> *mut c_void {
    bump_c();
    // SAFETY: the caller keeps C's `malloc` contract, which is glibc's `__libc_malloc`'s.
    unsafe { __libc_malloc(size) }
}

/// C `calloc`, interposed: counts the call, then returns glibc's `__libc_calloc(n, size)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn calloc(n: usize, size: usize) -> *mut c_void {
    bump_c();
    // SAFETY: the caller keeps C's `calloc` contract, which is glibc's `__libc_calloc`'s.
    unsafe { __libc_calloc(n, size) }
}

/// C `realloc`, interposed: counts the call (a resize may allocate), then returns glibc's
/// `__libc_realloc(ptr, size)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn realloc(ptr: *mut c_void, size: usize) -> *mut c_void {
    bump_c();
    // SAFETY: the caller keeps C's `realloc` contract, which is glibc's `__libc_realloc`'s.
    unsafe { __libc_realloc(ptr, size) }
}

/// C `memalign`, interposed: counts the call, then returns glibc's `__libc_memalign(align, size)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memalign(align: usize, size: usize) -> *mut c_void {
    bump_c();
    // SAFETY: the caller keeps C's `memalign` contract, which is glibc's `__libc_memalign`'s.
    unsafe { __libc_memalign(align, size) }
}

/// C11 `aligned_alloc`, interposed: counts the call, then returns glibc's
/// `__libc_memalign(align, size)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aligned_alloc(align: usize, size: usize) -> *mut c_void {
    bump_c();
    // SAFETY: the caller keeps C11's `aligned_alloc` contract (a power-of-two alignment), which
    // meets glibc's `__libc_memalign`'s.
    unsafe { __libc_memalign(align, size) }
}

/// POSIX `posix_memalign`, interposed: counts the call and, for a valid alignment (a power of two,
/// at least the size of a pointer; else EINVAL = 22), stores glibc's
/// `__libc_memalign(align, size)` in `*out` (ENOMEM = 12 when that fails).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn posix_memalign(out: *mut *mut c_void, align: usize, size: usize) -> i32 {
    bump_c();
    if align < std::mem::size_of::<usize>() || !align.is_power_of_two() {
        return 22; // EINVAL
    }
    // SAFETY: the alignment was checked above; glibc's memalign has no other precondition.
    let p = unsafe { __libc_memalign(align, size) };
    if p.is_null() && size != 0 {
        return 12; // ENOMEM
    }
    // SAFETY: POSIX requires `out` to point to writable storage for one pointer.
    unsafe { *out = p };
    0
}

/// Allocations (rust, c) made by `f` on this thread.
fn count<T>(f: impl FnOnce() -> T) -> (u64, u64, T) {
    let r0 = RUST_ALLOCS.with(|n| n.get());
    let c0 = C_ALLOCS.with(|n| n.get());
    COUNTING.with(|c| c.set(true));
    let out = f();
    COUNTING.with(|c| c.set(false));
    (
        RUST_ALLOCS.with(|n| n.get()) - r0,
        C_ALLOCS.with(|n| n.get()) - c0,
        out,
    )
}

fn in_use_bytes() -> usize {
    // SAFETY: mallinfo2 takes no arguments and only reads the allocator's statistics.
    let m = unsafe { mallinfo2() };
    m.uordblks + m.hblkhd
}

/// The allocation sites captured: for each backtrace, the innermost frame in this repository's
/// code outside the allocator and this test (`function at ./path:line`), with counts.
fn allocation_sites() -> String {
    let traces = std::mem::take(&mut *SITES.lock().unwrap());
    let mut sites: Vec<(String, usize)> = Vec::new();
    for b in &traces {
        let text = b.to_string();
        let lines: Vec<&str> = text.lines().collect();
        let site = lines
            .windows(2)
            .find_map(|w| {
                let at = w[1].trim().strip_prefix("at ./")?;
                (!at.starts_with("tests/")).then(|| {
                    format!(
                        "{} at ./{at}",
                        w[0].trim().split_once(": ").map_or(w[0].trim(), |(_, f)| f)
                    )
                })
            })
            .unwrap_or_else(|| {
                lines
                    .iter()
                    .take(12)
                    .copied()
                    .collect::<Vec<_>>()
                    .join("\n")
            });
        match sites.iter_mut().find(|(s, _)| *s == site) {
            Some((_, n)) => *n += 1,
            None => sites.push((site, 1)),
        }
    }
    if sites.is_empty() {
        return "no backtraces captured".into();
    }
    let mut out = format!("sites of the first {} allocations:", traces.len());
    for (s, n) in &sites {
        out.push_str(&format!("\n  {n:>3} x {s}"));
    }
    out
}

fn benchmark() -> System {
    build(&RunSpec::default())
}

fn build(spec: &RunSpec) -> System {
    let spec = spec.clone();
    let (mut desc, source) = SystemDescription::load(&dist().join("benchmark.ssp")).unwrap();
    apply_spec(&mut desc, &spec);
    System::build(&desc, &source, &system_options(&spec)).unwrap()
}

/// The counters see allocations of this binary and of code inside a dlopen'ed FMU.
fn assert_counters_work() {
    let (r, c, v) = count(|| std::hint::black_box(Vec::<u64>::with_capacity(7)));
    drop(v);
    assert!(
        r >= 1 && c >= 1,
        "the counting allocator / malloc interposition saw nothing (rust {r}, c {c})"
    );

    let fmu = Fmu::load(&dist().join("marths_structure.fmu")).unwrap();
    let mut s = fmu.instantiate("probe").unwrap();
    let var = fmu
        .variable("ground_motion")
        .expect("the structure FMU has ground_motion")
        .clone();
    // The FMU copies the string into its own heap (a Rust String in the cdylib): an allocation the
    // global allocator cannot see and malloc interposition must.
    let (r, c, res) = count(|| s.set(&var, &Value::String("kobe".into())));
    res.unwrap();
    assert!(
        c > r,
        "malloc interposition does not see allocations inside the FMU (fmi2SetString: rust {r}, c {c}); the check below would pass vacuously"
    );
}

#[test]
fn communication_points_do_not_allocate() {
    let _serial = serial();
    assert_counters_work();
    let mut sys = benchmark();
    for _ in 0..WARMUP_STEPS {
        sys.step().unwrap();
    }
    let mut row = Vec::new();
    sys.outputs_into(&mut row); // sized once; later calls reuse it
    CAPTURE.with(|c| c.set(true));
    let before = in_use_bytes();
    let (rust, c, res) = count(|| -> anyhow::Result<()> {
        for _ in 0..MEASURED_STEPS {
            sys.step()?;
            sys.outputs_into(&mut row);
        }
        Ok(())
    });
    let after = in_use_bytes();
    CAPTURE.with(|c| c.set(false));
    res.unwrap();
    let fmu_side = c.saturating_sub(rust);
    assert!(
        rust == 0 && c == 0,
        "{MEASURED_STEPS} System::step calls allocated: {rust} times in the master/fmi crate \
         ({:.2} per step), {c} times process-wide ({fmu_side} not from this binary's Rust code, \
         i.e. inside the FMUs or libc: {:.2} per step)\n{}",
        rust as f64 / MEASURED_STEPS as f64,
        fmu_side as f64 / MEASURED_STEPS as f64,
        allocation_sites()
    );
    assert_eq!(
        after,
        before,
        "heap in use grew by {} bytes over {MEASURED_STEPS} steps (mallinfo2)",
        after as i64 - before as i64
    );
    sys.terminate().unwrap();
}

#[test]
fn other_configurations_do_not_allocate() {
    let _serial = serial();
    use marths::benchmark::mode::ControllerMode;
    use marths::engine::cosim::Algorithm;
    let base = RunSpec::default();
    let cases = [
        (
            "LQG",
            RunSpec {
                controller: ControllerMode::Lqg,
                ..base.clone()
            },
        ),
        (
            "H-infinity",
            RunSpec {
                controller: ControllerMode::Hinf,
                ..base.clone()
            },
        ),
        (
            "open loop",
            RunSpec {
                controller: ControllerMode::OpenLoop,
                ..base.clone()
            },
        ),
        (
            "uncertain plant, no noise",
            RunSpec {
                uncertain: true,
                plant_seed: 7,
                noise: false,
                ..base.clone()
            },
        ),
        (
            "16 substeps (paper)",
            RunSpec {
                substeps: 16,
                ..base.clone()
            },
        ),
        (
            "Jacobi, RCHP",
            RunSpec {
                algorithm: Algorithm::Jacobi,
                ..base.clone()
            },
        ),
    ];
    let mut failures = Vec::new();
    for (label, spec) in &cases {
        let mut sys = build(spec);
        for _ in 0..WARMUP_STEPS {
            sys.step().unwrap();
        }
        let steps = MEASURED_STEPS / 4;
        let (rust, c, res) = count(|| -> anyhow::Result<()> {
            for _ in 0..steps {
                sys.step()?;
            }
            Ok(())
        });
        res.unwrap();
        if c != 0 {
            failures.push(format!(
                "{label}: {c} allocations in {steps} steps ({rust} in the master)"
            ));
        }
        sys.terminate().unwrap();
    }
    assert!(
        failures.is_empty(),
        "per-step allocations:\n{}",
        failures.join("\n")
    );
}

#[test]
fn realtime_loop_does_not_allocate_per_step() {
    let _serial = serial();
    // Allocations of the pacing loop alone: run_realtime(n2) - run_realtime(n1) minus those of the
    // n2 - n1 extra System::step calls themselves (0 once the test above passes).
    let (n1, n2) = (100usize, 600usize);
    let period = std::time::Duration::from_secs_f64(marths_benchmark::DT_S);
    let mut sys = benchmark();
    for _ in 0..WARMUP_STEPS {
        sys.step().unwrap();
    }
    let (_, steps_c, res) = count(|| -> anyhow::Result<()> {
        for _ in 0..(n2 - n1) {
            sys.step()?;
        }
        Ok(())
    });
    res.unwrap();
    let (_, c1, r1) = count(|| realtime::run_realtime(&mut sys, n1, period));
    let (_, c2, r2) = count(|| realtime::run_realtime(&mut sys, n2, period));
    let (r1, r2) = (r1.unwrap(), r2.unwrap());
    assert_eq!((r1.points, r2.points, r2.latency.n), (n1, n2, n2));
    let own = c2 as i64 - c1 as i64 - steps_c as i64;
    assert_eq!(
        own, 0,
        "run_realtime allocates per step: {c1} allocations for {n1} steps, {c2} for {n2}, of which {steps_c} are the System::step calls'"
    );
    sys.terminate().unwrap();
}
