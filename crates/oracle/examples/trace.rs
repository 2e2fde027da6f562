//! Prints a per-step trace of one expert episode (debugging aid):
//! `cargo run --release -p wiresort-oracle --example trace -- [cables] N SEED [ORDER...]`
//! (ORDER as given, not repaired; for wires the crossings and the repaired order are printed,
//! at the start of every approach the crossings again and every end's error to its slot, and at
//! the start of every carry the other wires lifted with the held one).

use wiresort_env::{EnvConfig, WireSortEnv};
use wiresort_oracle::{Expert, ObjectGeometry, Phase, TaskView};

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let cables = args.first().is_some_and(|a| a == "cables");
    if cables {
        args.remove(0);
    }
    let sticks: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(1);
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let order: Vec<usize> = if args.len() > 2 {
        args[2..].iter().filter_map(|s| s.parse().ok()).collect()
    } else {
        (0..sticks).collect()
    };
    let cfg = if cables { EnvConfig::for_cables(sticks) } else { EnvConfig::for_sticks(sticks) };
    let geometry = ObjectGeometry::of(&cfg);
    let mut env = WireSortEnv::new(cfg).expect("env");
    env.reset(seed).expect("reset");
    let wires = env.wires();
    if !wires.is_empty() {
        for (i, w) in wires.iter().enumerate() {
            let c = w.polyline[0];
            println!(
                "wire {i}: clamp exit ({:+.3},{:+.3}) grasp ({:+.3},{:+.3}) slot ({:+.3},{:+.3})",
                c[0], c[1], w.grasp[0], w.grasp[1], w.slot.pos[0], w.slot.pos[1]
            );
        }
        println!(
            "on top: {:?}, episode order: {:?}",
            wiresort_env::cable_task::on_top_pairs(&wires),
            wiresort_oracle::physical_order::episode_order(&order, &env)
        );
    }
    let mut expert = Expert::for_env(order, env.config());
    let mut placed = String::new();
    let mut last_phase = None;
    loop {
        let p = env.privileged();
        let v = TaskView::from_privileged(&p, geometry);
        let s = expert.act(&p);
        let st = v.objects[s.active];
        let others: String = (0..v.objects.len())
            .filter(|&i| i != s.active)
            .map(|i| {
                format!(
                    " s{i} ({:+.3},{:+.3},{:.3})",
                    v.objects[i].pos[0], v.objects[i].pos[1], v.objects[i].pos[2]
                )
            })
            .collect();
        println!(
            "{:>3} {:<9} s{} eef ({:+.3},{:+.3},{:.3}) fh {:+.2} stick ({:+.3},{:+.3},{:.3}) yaw {:+.2} w {:.3} a [{}]{others} placed [{placed}]",
            env.elapsed(),
            s.phase.name(),
            s.active,
            v.eef_pos[0],
            v.eef_pos[1],
            v.eef_pos[2],
            v.finger_heading(),
            st.pos[0],
            st.pos[1],
            st.pos[2],
            st.yaw,
            v.gripper_width,
            s.action.0.iter().map(|x| format!("{x:+.2}")).collect::<Vec<_>>().join(" ")
        );
        if !wires.is_empty() && s.phase == Phase::Approach && last_phase != Some(Phase::Approach) {
            // Which wire lies on which now: two wires each on top of the other have wrapped.
            let now = env.wires();
            println!("    on top now: {:?}", wiresort_env::cable_task::on_top_pairs(&now));
            // Each end's distance from its slot (mm) and signed direction error (degrees).
            let errs: Vec<String> = now
                .iter()
                .enumerate()
                .map(|(i, w)| {
                    let e = w.error();
                    let slot_yaw = wiresort_sim::rotation::heading_of_x_axis(&w.slot.quat);
                    let signed = wiresort_oracle::fsm::wrap_pi(w.tip_heading() - slot_yaw);
                    format!("w{i} {:.1} mm {:+.1}°", 1000.0 * e.pos, signed.to_degrees())
                })
                .collect();
            println!("    ends now: {}", errs.join(", "));
        }
        if !wires.is_empty() && s.phase == Phase::Transport && last_phase == Some(Phase::Lift) {
            // Other wires raised 2 cm or more off the table at the end of the lift came up with the
            // held one (closed on together, hooked on a finger, or lying on it).
            let with: Vec<usize> = (0..v.bodies.len())
                .filter(|&j| j != s.active && v.bodies[j].iter().any(|p| p[2] > geometry.resting_z + 0.02))
                .collect();
            if !with.is_empty() {
                println!("    lifted with s{}: {with:?}", s.active);
            }
        }
        last_phase = Some(s.phase);
        let out = env.step(&s.action).expect("step");
        placed = out.info.placed.iter().map(|&p| if p { '1' } else { '0' }).collect();
        if out.done() {
            println!(
                "done: success {} after {} steps {:?} errors {:?}",
                out.success,
                env.elapsed(),
                out.info.divergence,
                out.info.placement_errors
            );
            break;
        }
    }
}
