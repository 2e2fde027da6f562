//! Segment-count convergence of the wire task on its own motion: the expert grasps the wire 2 cm
//! from its free end, carries it to its slot, lays it in, releases and retreats, on a wire of 2K
//! segments; the same actions are then replayed open loop on K segments from the same seeded
//! layout (one curve, discretised), and the free end's pose after a further 2.5 s idle is
//! compared. Prints one row per K.
//!
//! `cargo run --release -p wiresort-oracle --example wire_convergence -- [SEEDS] [K...]`

use wiresort_oracle::convergence::grasp_and_drag_difference;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seeds: u64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(5);
    let ks: Vec<usize> = if args.len() > 1 {
        args[1..].iter().filter_map(|s| s.parse().ok()).collect()
    } else {
        vec![6, 7, 8, 10, 12, 14]
    };
    println!(
        "K  | 2K | free-end shift K vs 2K (mm): mean / max over {seeds} seeds | direction (°) max | replays in tolerance"
    );
    for k in ks {
        let rows: Vec<_> =
            (0..seeds).map(|s| grasp_and_drag_difference(k, s).expect("convergence run")).collect();
        let mean = rows.iter().map(|r| r.position).sum::<f64>() / rows.len() as f64;
        let max = rows.iter().map(|r| r.position).fold(0.0, f64::max);
        let dir = rows.iter().map(|r| r.direction).fold(0.0, f64::max);
        let ok = rows.iter().filter(|r| r.both_in_slot).count();
        println!(
            "{k:2} | {:2} | {:6.2} / {:6.2} | {:5.2} | {ok}/{}",
            2 * k,
            mean * 1e3,
            max * 1e3,
            dir.to_degrees(),
            rows.len()
        );
    }
}
