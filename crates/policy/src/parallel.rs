//! Running hand-written loops on libtorch's own OpenMP thread team.
//!
//! libtorch's CPU ops run on an OpenMP team whose threads spin for a while after each op. A loop
//! of ours that spawned its own threads would then fight those spinning threads for the same
//! cores (measured: a third slower than the tch ops it replaced, with a quarter of the time in
//! libgomp's spin loop). So [`run_parts`] hands the work to the same team through libgomp's
//! `GOMP_parallel` — the entry point `#pragma omp parallel` compiles to — found at run time in the
//! libgomp that libtorch loaded. Without it (another OpenMP runtime, or none) the parts run on
//! scoped std threads.

use std::ffi::c_void;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::{Mutex, OnceLock};

type Parallel = unsafe extern "C" fn(extern "C" fn(*mut c_void), *mut c_void, u32, u32);
type Query = unsafe extern "C" fn() -> i32;

/// libgomp's entry points.
struct Omp {
    parallel: Parallel,
    thread_num: Query,
    num_threads: Query,
}

fn omp() -> Option<&'static Omp> {
    static OMP: OnceLock<Option<Omp>> = OnceLock::new();
    OMP.get_or_init(|| {
        let find = |name: &std::ffi::CStr| {
            // SAFETY: dlsym with RTLD_DEFAULT only looks the symbol up in the loaded libraries.
            let p = unsafe { libc::dlsym(libc::RTLD_DEFAULT, name.as_ptr()) };
            (!p.is_null()).then_some(p)
        };
        let (p, t, n) =
            (find(c"GOMP_parallel")?, find(c"omp_get_thread_num")?, find(c"omp_get_num_threads")?);
        // SAFETY: the symbols are libgomp's functions with these C signatures (libgomp's ABI).
        unsafe {
            Some(Omp {
                parallel: std::mem::transmute::<*mut c_void, Parallel>(p),
                thread_num: std::mem::transmute::<*mut c_void, Query>(t),
                num_threads: std::mem::transmute::<*mut c_void, Query>(n),
            })
        }
    })
    .as_ref()
}

/// What the OpenMP callback needs.
struct Job<'a> {
    f: &'a (dyn Fn(usize) + Sync),
    parts: usize,
    omp: &'static Omp,
    panic: Mutex<Option<Box<dyn std::any::Any + Send>>>,
}

extern "C" fn run_job(data: *mut c_void) {
    // SAFETY: `data` is the `Job` that `run_parts` passed and keeps alive until GOMP_parallel
    // returns.
    let job = unsafe { &*(data as *const Job) };
    // SAFETY: called inside a parallel region, as libgomp's API requires.
    let (me, team) = unsafe { ((job.omp.thread_num)() as usize, (job.omp.num_threads)().max(1) as usize) };
    let result = catch_unwind(AssertUnwindSafe(|| {
        for part in (me..job.parts).step_by(team) {
            (job.f)(part);
        }
    }));
    if let Err(e) = result {
        *job.panic.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
    }
}

/// Calls `f(part)` for every part in `0..parts`, spread over `parts` threads of libtorch's
/// OpenMP team (or scoped std threads); returns when all are done. A panic in a part is
/// re-raised here.
pub fn run_parts(parts: usize, f: &(dyn Fn(usize) + Sync)) {
    if parts <= 1 {
        (0..parts).for_each(f);
        return;
    }
    match omp() {
        Some(omp) => {
            let job = Job { f, parts, omp, panic: Mutex::new(None) };
            // SAFETY: `run_job` only reads `job`, which outlives the call (GOMP_parallel joins
            // the team before it returns).
            unsafe { (omp.parallel)(run_job, &job as *const Job as *mut c_void, parts as u32, 0) };
            if let Some(e) = job.panic.into_inner().unwrap_or_else(|p| p.into_inner()) {
                resume_unwind(e);
            }
        }
        None => std::thread::scope(|s| {
            for part in 1..parts {
                s.spawn(move || f(part));
            }
            f(0);
        }),
    }
}

/// libtorch's intra-op thread count (at least 1).
pub fn threads() -> usize {
    tch::get_num_threads().max(1) as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn every_part_runs_once() {
        let seen: Vec<AtomicUsize> = (0..7).map(|_| AtomicUsize::new(0)).collect();
        run_parts(7, &|p| {
            seen[p].fetch_add(1, Ordering::Relaxed);
        });
        assert!(seen.iter().all(|c| c.load(Ordering::Relaxed) == 1));
        assert!(omp().is_some(), "libtorch's libgomp is found");
    }

    #[test]
    fn a_panic_in_a_part_reaches_the_caller() {
        let r = catch_unwind(|| run_parts(3, &|p| assert!(p != 2, "part 2 fails")));
        assert!(r.is_err());
    }
}
