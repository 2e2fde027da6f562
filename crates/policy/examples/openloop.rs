//! Open-loop check of a BC checkpoint on a dataset's demos (debugging aid):
//! `cargo run --release -p wiresort-policy --example openloop -- RUN_DIR DATASET`.

use std::path::PathBuf;

use wiresort_dataset::DemoFile;
use wiresort_env::ObsLayout;
use wiresort_policy::load_policy;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(&a[0]);
    let sticks = wiresort_policy::checkpoint::load_meta(&dir).expect("checkpoint").obs_layout.objects();
    let mut p = load_policy(&dir, tch::Device::Cpu, &ObsLayout::new(sticks)).expect("checkpoint");
    let f = DemoFile::open(&PathBuf::from(&a[1])).expect("dataset");
    for name in f.mask("valid").expect("mask").iter().take(3) {
        let i = f.names().iter().position(|n| n == name).expect("demo");
        let d = f.demo(i).expect("demo");
        p.reset(0);
        let mut err = [0f64; 7];
        for t in 0..d.len() {
            let obs: Vec<f32> = d.obs.row(t).to_vec();
            let act = p.act(&obs).expect("act");
            for k in 0..7 {
                err[k] += ((act[k] - d.actions[[t, k]]) as f64).abs() / d.len() as f64;
            }
        }
        println!("{name}: mean |error| per action dim {:?}", err.map(|e| (e * 1000.0).round() / 1000.0));
    }
}
