//! Stepping allocates nothing: a counting global allocator watches `sim::step` and
//! `Env::step_into` on every plant, and `BatchEnv::step` (allocation at reset is allowed).

mod common;

use softpneu::envs::{BatchEnv, Env};
use softpneu::task::Info;
use softpneu::{step, Action, Model, Scenario};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
/// Bytes live on the watched thread's heap (allocations less deallocations, wrapping).
static LIVE: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Only the stepping thread's allocations count: libtest's main thread allocates now and
    // then while a test runs (seen as 4 stray allocations in 1 run out of 3).
    static WATCHED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    // The memory-estimate test's thread: its bytes are counted, not its allocations.
    static WEIGHED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn count() {
    if WATCHED.with(|w| w.get()) {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
    }
}

fn live(delta: isize) {
    if WEIGHED.with(|w| w.get()) {
        if delta >= 0 {
            LIVE.fetch_add(delta as usize, Ordering::SeqCst);
        } else {
            LIVE.fetch_sub((-delta) as usize, Ordering::SeqCst);
        }
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        live(l.size() as isize);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        live(-(l.size() as isize));
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        live(n as isize - l.size() as isize);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_allocates_nothing() {
    WATCHED.with(|w| w.set(true));
    // The last two under the linearly implicit mechanics, the ExtenSA with a payload hung.
    let implicit = [softpneu::scenario::parse_override("sim.mechanics=\"rosenbrock\"").unwrap()];
    let payload = [implicit[0].clone(), softpneu::scenario::parse_override("payload.mass_kg=0.5").unwrap()];
    let cases: [(&str, &[(String, toml::Value)]); 6] = [
        ("pneumatic_demo.toml", &[]),
        ("extensa_hold.toml", &[]),
        ("bha_compliant.toml", &[]),
        ("bha_reach.toml", &[]),
        ("extensa_hold.toml", &payload),
        ("bha_compliant.toml", &implicit),
    ];
    for (file, overrides) in cases {
        let m = Arc::new(Model::new(Scenario::load(Some(&common::scenarios_dir().join(file)), overrides).unwrap()).unwrap());
        let mut env = Env::new(m.clone(), 0).unwrap();
        env.reset(Some(1)).unwrap();
        let space = env.action_space();
        let action: Vec<f64> = space.low.iter().zip(&space.high).map(|(l, h)| 0.5 * (l + h)).collect();
        let mut obs = vec![0.0f32; env.observation_space().len()];
        let mut info = Info::default();
        env.step_into(&action, &mut obs, &mut info).unwrap();
        let before = ALLOCS.load(Ordering::SeqCst);
        for _ in 0..200 {
            env.step_into(&action, &mut obs, &mut info).unwrap();
        }
        let env_allocs = ALLOCS.load(Ordering::SeqCst) - before;
        let mut st = m.reset(2, 0).unwrap();
        let phys = &action[..m.chambers()];
        let before = ALLOCS.load(Ordering::SeqCst);
        for _ in 0..200 {
            step(&m, &mut st, &Action::Pressure(phys)).unwrap();
        }
        let sim_allocs = ALLOCS.load(Ordering::SeqCst) - before;
        assert_eq!(
            (env_allocs, sim_allocs),
            (0, 0),
            "{file}: Env::step_into allocated {env_allocs}×, sim::step {sim_allocs}× in 200 steps"
        );
    }
    // In the same test: the counter is global, and a second test thread would be counted.
    batch_step_allocates_nothing();
}

/// `BatchEnv::step` allocates nothing inside an episode (it collected a `Vec` of per-env
/// results on every call before). On a pool, the one allocation left is rayon's: each call
/// injects one job into the pool's queue, which grows by a block every 63 injections.
fn batch_step_allocates_nothing() {
    for (file, threads) in [("extensa_reach.toml", Some(1)), ("extensa_reach.toml", Some(2)), ("bha_reach.toml", Some(2))] {
        let m = Arc::new(Model::new(Scenario::from_file(common::scenarios_dir().join(file)).unwrap()).unwrap());
        let n = 8;
        let mut batch = BatchEnv::new(m, n, threads).unwrap();
        let ol = batch.obs_len();
        let mut obs = vec![0.0f32; n * ol];
        let mut infos = vec![Info::default(); n];
        batch.reset(Some(3), None, &mut obs, &mut infos).unwrap();
        let space = batch.envs()[0].action_space();
        let one: Vec<f64> = space.low.iter().zip(&space.high).map(|(l, h)| 0.5 * (l + h)).collect();
        let actions: Vec<f64> = (0..n).flat_map(|_| one.iter().copied()).collect();
        let (mut rewards, mut term, mut trunc) = (vec![0.0; n], vec![false; n], vec![false; n]);
        // Warm the pool's queues before counting, and let its threads finish starting (their
        // start-up allocates on their own threads, at a time the machine's load decides).
        for _ in 0..5 {
            batch.step(&actions, &mut obs, &mut rewards, &mut term, &mut trunc, &mut infos).unwrap();
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
        let before = ALLOCS.load(Ordering::SeqCst);
        for _ in 0..100 {
            batch.step(&actions, &mut obs, &mut rewards, &mut term, &mut trunc, &mut infos).unwrap();
        }
        let allocs = ALLOCS.load(Ordering::SeqCst) - before;
        assert!(!trunc.iter().any(|&t| t), "{file}: stayed inside the episode");
        let allowed = if threads == Some(1) { 0 } else { 100 / 63 + 1 };
        assert!(allocs <= allowed, "{file}, threads {threads:?}: BatchEnv::step allocated {allocs}× in 100 steps");
    }
}

/// The up-front memory estimate of a batch (`Env::footprint_bytes`, used to refuse a
/// `num_envs` that would not fit) against the heap a batch really takes: never below it, and
/// not more than 5 % above (it is exact today: 4 148 B on the bench, 6 116 B on ExtenSA-Reach,
/// 6 950 B on BHA-Reach).
#[test]
fn the_batch_memory_estimate_matches_what_a_batch_allocates() {
    for file in ["pneumatic_demo.toml", "extensa_reach.toml", "extensa_hold.toml", "bha_reach.toml", "bha_compliant.toml"] {
        let m = Arc::new(Model::new(Scenario::from_file(common::scenarios_dir().join(file)).unwrap()).unwrap());
        let mut one = Env::new(m.clone(), 0).unwrap();
        one.reset(Some(1)).unwrap();
        let estimate = one.footprint_bytes();
        let n = 256;
        WEIGHED.with(|w| w.set(true));
        let before = LIVE.load(Ordering::SeqCst);
        let copies: Vec<Env> = vec![one.clone(); n];
        let measured = (LIVE.load(Ordering::SeqCst).wrapping_sub(before)) as f64 / n as f64;
        WEIGHED.with(|w| w.set(false));
        drop(copies);
        let ratio = estimate as f64 / measured;
        assert!((1.0..=1.05).contains(&ratio), "{file}: estimate {estimate} B per env, measured {measured:.0} B");
    }
}
