//! Stepping a structure must not allocate (real-time use): a counting allocator watches this thread.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use marths_benchmark::{DT_S, InterfaceForce};
use marths_structure_model::{FrameKind, Structure};

struct Counting;

thread_local! {
    static WATCHING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: both methods forward to `System` with the caller's arguments unchanged; counting touches
// thread-locals only and never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if WATCHING.with(Cell::get) {
            ALLOCATIONS.with(|n| n.set(n.get() + 1));
        }
        // SAFETY: the caller keeps `GlobalAlloc::alloc`'s contract, which is `System`'s.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller keeps `GlobalAlloc::dealloc`'s contract, which is `System`'s.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

#[test]
fn evaluate_step_outputs_and_set_state_do_not_allocate() {
    for kind in [FrameKind::Reference, FrameKind::Substructure] {
        let mut s = Structure::new(kind, DT_S);
        let saved = s.state().clone();
        WATCHING.with(|w| w.set(true));
        for k in 0..2000 {
            let ag = (k as f64 * 0.01).sin();
            let force = InterfaceForce {
                f_x: 10.0 * ag,
                m_j7: ag,
                m_j6: -ag,
            };
            s.evaluate(ag + 0.5, force);
            s.step(ag, force);
            s.outputs();
        }
        s.set_state(&saved).unwrap();
        s.reset();
        WATCHING.with(|w| w.set(false));
        assert_eq!(ALLOCATIONS.with(Cell::get), 0, "{kind:?}");
    }
}
