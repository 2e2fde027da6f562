//! Physics validation of the wire model (MuJoCo cable + elasticity plugin): the cantilever under
//! its own weight matches Euler–Bernoulli beam theory, and a passive settle does not gain energy.

use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use wiresort_sim::cable::{CableSpec, cantilever_xml, load_cable_plugin};

/// What a clamped cable does after `seconds` of passive settling.
struct Settled {
    /// Tip drop below the clamp height (m).
    sag: f64,
    /// Largest kinetic energy (J) over the last half of the run.
    late_kinetic: f64,
    /// Largest kinetic energy (J) over the first tenth.
    early_kinetic: f64,
    /// MuJoCo warnings raised.
    warnings: i32,
}

fn settle(spec: &CableSpec, seconds: f64) -> Settled {
    load_cable_plugin().expect("cable plugin");
    let z = 1.0;
    let model = MjModel::from_xml_string(&cantilever_xml(spec, z)).expect("cantilever compiles");
    let tip = model.name_to_id(MjtObjBase::mjOBJ_SITE, "w0_S_last").expect("tip site");
    let mut data = MjData::new(&model);
    let steps = (seconds / 0.002).round() as usize;
    let (mut early, mut late) = (0.0f64, 0.0f64);
    for k in 0..steps {
        data.step();
        let kinetic = data.energy()[1];
        assert!(kinetic.is_finite(), "diverged at step {k}");
        if k < steps / 10 {
            early = early.max(kinetic);
        } else if k >= steps / 2 {
            late = late.max(kinetic);
        }
    }
    let warnings = data.ffi().warning.iter().map(|w| w.number).sum();
    Settled { sag: z - data.site_xpos()[tip][2], late_kinetic: late, early_kinetic: early, warnings }
}

/// A 10 cm cantilever of the hook-up wire: in the small-deflection regime (sag ≈ 4 % of the
/// length).
fn short_cantilever(segments: usize) -> CableSpec {
    CableSpec::hookup(0.10, segments)
}

#[test]
fn cantilever_sag_matches_euler_bernoulli() {
    // 2 cm and 1 cm segments: the clamp correction holds at both; then the wire task's wire
    // (UL 1015 18 AWG), 12 cm in 2 cm and 1 cm segments.
    let task_wire = |segments| CableSpec {
        material: wiresort_sim::cable::WireMaterial::ul1015_18awg(),
        ..CableSpec::hookup(0.12, segments)
    };
    for spec in [short_cantilever(5), short_cantilever(10), task_wire(6), task_wire(12)] {
        let segments = spec.segments;
        let s = settle(&spec, 4.0);
        let theory = spec.cantilever_sag();
        assert!(theory < 0.1 * spec.length, "small-deflection regime: {theory} m over {} m", spec.length);
        let err = s.sag / theory - 1.0;
        eprintln!(
            "{segments} segments: sag {:.3} mm, beam theory {:.3} mm ({:+.2} %)",
            1e3 * s.sag,
            1e3 * theory,
            100.0 * err
        );
        assert!(
            err.abs() < 0.05,
            "{segments} segments: sag {:.5} m vs beam theory {theory:.5} m ({:+.1} %)",
            s.sag,
            100.0 * err
        );
        assert_eq!(s.warnings, 0);
    }
}

#[test]
fn a_passive_settle_loses_energy_and_comes_to_rest() {
    let spec = CableSpec::hookup(0.30, 20);
    let s = settle(&spec, 60.0);
    assert_eq!(s.warnings, 0, "no MuJoCo warnings");
    assert!(s.early_kinetic > 1e-6, "the release moves the wire: {} J", s.early_kinetic);
    assert!(
        s.late_kinetic < 1e-3 * s.early_kinetic,
        "at rest: {} J late vs {} J early",
        s.late_kinetic,
        s.early_kinetic
    );
}

#[test]
fn a_missing_plugin_library_is_an_error_naming_the_folder() {
    let dir = std::env::temp_dir().join(format!("wiresort-no-plugins-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let e = wiresort_sim::cable::plugin_library(&dir).unwrap_err().to_string();
    assert!(e.contains(&dir.display().to_string()) && e.contains("libelasticity.so"), "{e}");
    assert!(wiresort_sim::cable::plugin_library(&wiresort_sim::cable::plugin_dir()).is_ok());
    std::fs::remove_dir_all(dir).ok();
}
