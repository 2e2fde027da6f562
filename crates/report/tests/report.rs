//! A report of a tiny pipeline run: report.md names every policy and every PNG it links exists
//! with the expected size.

use std::path::PathBuf;

use wiresort_pipeline::{Observer, Outcome, PipelineConfig};

struct Quiet;

impl Observer for Quiet {
    fn stage(&mut self, _: &str, _: Option<Outcome>, _: bool) {}
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let be = |o: usize| u32::from_be_bytes(bytes[o..o + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn a_pipeline_report_has_its_tables_and_plots() {
    let d = std::env::temp_dir().join(format!("wiresort-report-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    let tiny = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../pipeline/tests/tiny.json");
    let cfg = PipelineConfig::load(tiny.to_str().unwrap()).unwrap();
    wiresort_pipeline::run(&cfg, &d, tch::Device::Cpu, &mut Quiet).unwrap();
    let md = wiresort_report::write_report(&d, false).unwrap();
    let text = std::fs::read_to_string(&md).unwrap();
    for p in ["| mlp |", "| dpfm |", "| residual |", "Wilson", "| `collect` | ", "| `eval_residual` | "] {
        assert!(text.contains(p), "report.md lacks {p}:\n{text}");
    }
    let expected = [
        ("success.png", (900, 540)),
        ("episode_lengths.png", (900, 540)),
        ("phase_durations.png", (900, 540)),
        ("geometry.png", (700, 700)),
        ("bc_mlp_loss.png", (900, 540)),
        ("rl_residual_curves.png", (1800, 1080)),
        ("rl_residual_residual_hist.png", (900, 540)),
    ];
    for (f, size) in expected {
        assert!(text.contains(&format!("({f})")), "report.md does not link {f}");
        let bytes = std::fs::read(d.join(f)).unwrap();
        assert!(bytes.len() > 5_000, "{f} is nearly empty ({} bytes)", bytes.len());
        assert_eq!(png_size(&bytes), size, "{f}");
    }
    let e = wiresort_report::write_report(&d.join("collect"), false).unwrap_err().to_string();
    assert!(e.contains("not a pipeline, sweep, scaling or run directory"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}

/// An eval file with `k` successes of `n` episodes (the fields `wiresort eval --out` writes).
#[test]
fn a_pipeline_with_a_phase_detector_reports_its_training() {
    let d = std::env::temp_dir().join(format!("wiresort-report-phase-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    let cfg_file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../pipeline/tests/tiny_phase.json");
    let cfg = PipelineConfig::load(cfg_file.to_str().unwrap()).unwrap();
    wiresort_pipeline::run(&cfg, &d, tch::Device::Cpu, &mut Quiet).unwrap();
    let text = std::fs::read_to_string(wiresort_report::write_report(&d, false).unwrap()).unwrap();
    for p in ["### phase detector `phase`", "validation demos:", "(fit_phase_loss.png)", "(bc_mlp_loss.png)"]
    {
        assert!(text.contains(p), "report.md lacks {p}:\n{text}");
    }
    assert!(std::fs::metadata(d.join("fit_phase_loss.png")).unwrap().len() > 5_000);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn the_wire_task_geometry_draws_its_layouts_and_slots() {
    // Sticks and wires draw different pictures (start regions and goal bands against sampled wire
    // layouts and the comb's slots): a wire pipeline's report must not show the stick geometry.
    let d = std::env::temp_dir().join(format!("wiresort-geometry-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let (w, s) = (d.join("wires.png"), d.join("sticks.png"));
    wiresort_report::plot::geometry_png(&w, &wiresort_env::EnvConfig::for_cables(2), 5).unwrap();
    wiresort_report::plot::geometry_png(&s, &wiresort_env::EnvConfig::for_sticks(2), 5).unwrap();
    let (wb, sb) = (std::fs::read(&w).unwrap(), std::fs::read(&s).unwrap());
    assert_eq!(png_size(&wb), (700, 700));
    assert!(wb.len() > 5_000 && wb != sb);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn the_study_numbers_stand_beside_stick_policies_only() {
    use wiresort_env::TaskKind;
    assert_eq!(wiresort_report::study_reference(TaskKind::Sticks, 2, "dpfm"), Some(0.60));
    assert_eq!(wiresort_report::study_reference(TaskKind::Sticks, 3, "dpfm"), None);
    // The study had no wire task: a wire pipeline's table shows no study column values.
    assert_eq!(wiresort_report::study_reference(TaskKind::Cables, 2, "dpfm"), None);
}

fn eval_file(path: &std::path::Path, k: usize, n: usize) {
    let per: Vec<_> = (0..n)
        .map(|i| serde_json::json!({"seed": i, "success": i < k, "ret": 1.0, "length": 100, "final_phase": null}))
        .collect();
    let v = serde_json::json!({"success_rate": k as f64 / n as f64, "return_mean": 1.0, "per_episode": per});
    std::fs::write(path, v.to_string()).unwrap();
}

#[test]
fn a_scaling_report_pools_evals_per_point_and_plots_each_series() {
    let d = std::env::temp_dir().join(format!("wiresort-scaling-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    for (name, k) in [("a50", 10), ("a200", 40), ("a200b", 30), ("b200", 45)] {
        eval_file(&d.join(format!("{name}.json")), k, 50);
    }
    let spec = serde_json::json!({"title": "scaling test", "points": [
        {"series": "MLP", "demos": 200, "evals": ["a200.json", "a200b.json"]},
        {"series": "MLP", "demos": 50, "evals": ["a50.json"]},
        {"series": "DPFM", "demos": 200, "evals": ["b200.json"]},
    ]});
    std::fs::write(d.join("scaling.json"), spec.to_string()).unwrap();
    let text = std::fs::read_to_string(wiresort_report::write_report(&d, false).unwrap()).unwrap();
    // 40 + 30 of 100 pooled: 70 %, Wilson 60–78 %.
    assert!(text.contains("| MLP | 200 | 70.0 % | 60–78 % | 100 |"), "{text}");
    assert!(text.contains("| MLP | 50 | 20.0 % |") && text.contains("| DPFM | 200 | 90.0 % |"), "{text}");
    assert_eq!(png_size(&std::fs::read(d.join("scaling.png")).unwrap()), (900, 540));
    // An unknown key is refused, naming the file.
    std::fs::write(d.join("scaling.json"), r#"{"title": "x", "points": [], "extra": 1}"#).unwrap();
    let e = wiresort_report::write_report(&d, false).unwrap_err().to_string();
    assert!(e.contains("scaling.json") && e.contains("extra"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}
