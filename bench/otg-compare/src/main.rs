//! Per-update time and heap allocations of the two Ruckig crates on a 6-DOF follow loop.
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;
struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 { ALLOCS.fetch_add(1, Ordering::Relaxed); System.alloc(l) }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) { System.dealloc(p, l) }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 { ALLOCS.fetch_add(1, Ordering::Relaxed); System.realloc(p, l, n) }
}
#[global_allocator]
static A: Counting = Counting;
const DT: f64 = 0.005; // 200 Hz
const N: usize = 20000;
fn target(k: usize) -> [f64; 6] {
    // A new target every 4 cycles (50 Hz stream): two-sine heave in leg space.
    let t = (k / 4) as f64 * 0.02;
    let z = 10.0 * (std::f64::consts::TAU * 0.5 * t).sin() + 5.0 * (std::f64::consts::TAU * 0.23 * t).sin();
    std::array::from_fn(|i| 100.0 + z * (1.0 + 0.05 * i as f64))
}
fn stats(name: &str, mut ns: Vec<f64>, allocs: u64) {
    ns.sort_by(f64::total_cmp);
    let mean = ns.iter().sum::<f64>() / ns.len() as f64;
    println!("{name}: mean {:.2} us, p99 {:.2} us, max {:.2} us, allocations/update {:.2}", mean / 1e3, ns[ns.len() * 99 / 100] / 1e3, ns[ns.len() - 1] / 1e3, allocs as f64 / ns.len() as f64);
}
/// Times `update` (one follow cycle given the cycle's target) over `N` cycles, counting the
/// heap allocations it makes, and prints the figures under `name`.
fn measure(name: &str, mut update: impl FnMut(&[f64; 6])) {
    let mut ns = Vec::with_capacity(N);
    let before = ALLOCS.load(Ordering::Relaxed);
    for k in 0..N {
        let t = target(k);
        let s = Instant::now();
        update(&t);
        ns.push(s.elapsed().as_nanos() as f64);
    }
    stats(name, ns, ALLOCS.load(Ordering::Relaxed) - before);
}
fn main() {
    {
        use rsruckig::prelude::*;
        let mut otg = Ruckig::<6, ThrowErrorHandler>::new(None, DT);
        let mut input = InputParameter::<6>::new(None);
        let mut output = OutputParameter::<6>::new(None);
        for i in 0..6 { input.current_position[i] = 100.0; input.max_velocity[i] = 90.0; input.max_acceleration[i] = 1100.0; input.max_jerk[i] = 20000.0; }
        measure("rsruckig 3.0.1 (stack, 6 DOF)", |t| {
            input.target_position.copy_from_slice(t);
            let r = otg.update(&input, &mut output);
            output.pass_to_input(&mut input);
            assert!(r.is_ok());
        });
    }
    {
        use ruckig::*;
        let mut otg = Ruckig::new_direct(6, DT);
        let mut input = InputParameter::new(6);
        let mut output = OutputParameter::new_direct(6);
        input.current_position = vec![100.0; 6]; input.max_velocity = vec![90.0; 6]; input.max_acceleration = vec![1100.0; 6]; input.max_jerk = vec![20000.0; 6];
        measure("ruckig 0.19.4 cxx, pass_to_input", |t| {
            input.target_position.copy_from_slice(t);
            let _ = otg.update(&mut input, &mut output);
            output.pass_to_input(&mut input);
        });
        measure("ruckig 0.19.4 cxx, state copied by hand", |t| {
            input.target_position.copy_from_slice(t);
            let _ = otg.update(&mut input, &mut output);
            input.current_position.copy_from_slice(&output.new_position);
            input.current_velocity.copy_from_slice(&output.new_velocity);
            input.current_acceleration.copy_from_slice(&output.new_acceleration);
        });
    }
}
