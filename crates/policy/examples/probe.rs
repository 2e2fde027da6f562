//! Probe (debugging aid): rolls out checkpoint A from reset SEED for T steps, then replays the
//! observation history into fresh copies of A and B (five noise seeds each) and prints their
//! actions at step T, e.g. to compare a DPFM and an MLP-BC policy at a state where one fails:
//! `cargo run --release -p wiresort-policy --example probe -- RUN_A RUN_B SEED T`.
use std::path::PathBuf;
use wiresort_env::{Action, EnvConfig, ObsLayout, WireSortEnv};
use wiresort_policy::load_policy;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let (da, db) = (PathBuf::from(&a[0]), PathBuf::from(&a[1]));
    let seed: u64 = a[2].parse().unwrap();
    let t_end: usize = a[3].parse().unwrap();
    let sticks = wiresort_policy::checkpoint::load_meta(&da).expect("checkpoint").obs_layout.objects();
    let lay = ObsLayout::new(sticks);
    let mut p = load_policy(&da, tch::Device::Cpu, &lay).unwrap();
    let mut env = WireSortEnv::new(EnvConfig::for_sticks(sticks)).unwrap();
    let mut obs = env.reset(seed).unwrap();
    p.reset(0);
    let mut hist = vec![];
    for _ in 0..t_end {
        hist.push(obs.clone());
        let act = p.act(&obs).unwrap();
        obs = env.step(&Action(act)).unwrap().obs;
    }
    hist.push(obs);
    for (name, d) in [("A", &da), ("B", &db)] {
        for s in 0..5u64 {
            let mut q = load_policy(d, tch::Device::Cpu, &lay).unwrap();
            q.reset(s);
            let mut last = [0f32; 7];
            for o in &hist {
                last = q.act(o).unwrap();
            }
            println!(
                "{name} seed {s}: [{}]",
                last.iter().map(|x| format!("{x:+.2}")).collect::<Vec<_>>().join(" ")
            );
        }
    }
}
