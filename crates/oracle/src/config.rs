//! Thresholds and gains of the expert (typed, documented, serialisable).

use serde::{Deserialize, Serialize};

/// Geometry thresholds of the phase machine and gains of the expert's proportional control.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OracleConfig {
    /// Approach: grip-site height above the stick centre (m).
    pub hover_height: f64,
    /// Grasp: grip-site height above the stick centre (m). The pads span 11.6 mm above to
    /// 4.4 mm below the grip site and the fingertips reach 9.3 mm below it.
    pub grasp_height: f64,
    /// Lift/Transport: grip-site height above the table top (m).
    pub carry_height: f64,
    /// Place: height of the stick's underside above the table when released (m).
    pub place_clearance: f64,
    /// Retreat: grip-site height above the table top to reach before the next stick (m).
    pub retreat_height: f64,
    /// Approach → Descend: horizontal distance grip site ↔ stick centre (m).
    pub align_xy_tol: f64,
    /// Approach → Descend: height error at hover (m).
    pub hover_z_tol: f64,
    /// Approach → Descend and Transport → Place: yaw alignment tolerance (rad).
    pub yaw_tol: f64,
    /// Descend → Grasp: height error (m).
    pub descend_z_tol: f64,
    /// Transport → Place: horizontal distance stick ↔ goal (m).
    pub place_xy_tol: f64,
    /// Grasp → Lift: at least this many steps with the fingers closing ...
    pub grasp_steps: usize,
    /// ... and a finger opening below the stick diameter plus this margin (m).
    pub grasp_width_margin: f64,
    /// Release → Retreat: steps with the fingers opening.
    pub release_steps: usize,
    /// Descend and Place give up waiting after this many steps.
    pub phase_timeout: usize,
    /// Position gain: action per metre of error (±1 saturates).
    pub pos_gain: f64,
    /// Yaw gain: action per radian of error.
    pub yaw_gain: f64,
    /// Gain holding the gripper axis vertical (action per radian of tilt).
    pub tilt_gain: f64,
    /// Largest arm action while carrying (Lift, Transport, Place): 1 is full speed (5 cm and
    /// 0.5 rad per step); a wire dragging its rest over the table needs less.
    pub carry_speed: f64,
    /// Opening (m) beyond which the expert stops opening the fingers (it holds the opening
    /// instead; the stick default, 1 m, always opens fully). Open fingers reach `opening/2 + 26 mm` to either
    /// side of the grip site, so neighbouring wires need room for it.
    pub open_width: f64,
    /// Before choosing the next object, reopen any placed earlier that is no longer placed
    /// (wires: moving one can drag another out of its slot). Off for sticks, whose datasets
    /// stay as recorded.
    pub recheck_placed: bool,
    /// Largest slide (m) of the grasp point along a stick's axis away from its centre, used when
    /// the open fingers would otherwise come down on another stick (`grasp_point`); 0 grasps at
    /// the centre (the study's expert, and the default for N ≤ 2). For wires: how far along the
    /// wire (its straight last segment, then its body behind it) the grasp may slide off the
    /// teeth of a solid comb.
    pub grasp_slide: f64,
    /// Finger opening (m) to descend with where the full opening (`open_width`) finds no grasp
    /// point clear of the other sticks; 0 never narrows.
    pub crowded_open_width: f64,
    /// Attempts per stick before the expert gives up on it.
    pub max_attempts: usize,
    /// Re-infer the phase from the state wherever the state contradicts it (the machine then
    /// labels states a learned policy reached: DAgger collection turns it on); off for the
    /// expert's own episodes, which it never changes.
    pub resync: bool,
    /// With `resync`: the active object is the one the hand heads to (the phase tracker's
    /// inference), not the planned one: in random or paired order either object is right, so
    /// the labels follow the policy's choice. DAgger collection turns it on for those orders.
    pub infer_order: bool,
    /// Standard deviation of Gaussian noise added to the executed arm action (DART-style data
    /// collection: the recorded label stays the expert's action, the state visits the expert's
    /// corrections). 0 executes the expert's action.
    pub action_noise: f64,
}

impl OracleConfig {
    /// The thresholds for `task`: the defaults for sticks; for wires the grasp is lower and more
    /// precise (the pads end 4.4 mm below the grip site and must straddle a 1.6 mm wire lying on
    /// the table: the grip site stops 4 mm above the wire's axis) and the carry lower (the rest of
    /// the wire hangs from the hand back to the clamp).
    ///
    /// With three or more sticks the grasp slides along the stick to keep the fingers off its
    /// neighbours (N ≤ 2 keeps the study's centre grasp, and its datasets their bytes).
    pub fn for_env(env: &wiresort_env::EnvConfig) -> Self {
        match env.task {
            wiresort_env::TaskKind::Sticks if env.objects >= 3 => {
                Self { grasp_slide: 0.06, crowded_open_width: 0.04, ..Self::default() }
            }
            wiresort_env::TaskKind::Sticks => Self::default(),
            wiresort_env::TaskKind::Cables => {
                let solid = env.cable_task().comb == wiresort_env::Comb::Solid;
                Self {
                    hover_height: 0.05,
                    grasp_height: 0.0032,
                    carry_height: 0.06,
                    place_clearance: 0.002,
                    retreat_height: 0.06,
                    align_xy_tol: 0.004,
                    descend_z_tol: 0.0015,
                    place_xy_tol: 0.006,
                    // The pads touch a wire of diameter d at an opening of d + 1 mm.
                    grasp_width_margin: 0.0015,
                    // Over the solid comb (N ≥ 3) faster: twice the gain (the OSC reaches about a
                    // quarter of a commanded step, so the P-controller's tail dominated descents
                    // and placing) and 1.5× the carry speed, which leaves the time that re-seating
                    // an end knocked out of its slot takes (docs/studies/wire_expert.md, "A faster expert,
                    // grasps behind the teeth").
                    pos_gain: if solid { 24.0 } else { 12.0 },
                    carry_speed: if solid { 0.6 } else { 0.4 },
                    recheck_placed: true,
                    open_width: 0.016,
                    // Along the wire, off the teeth of a solid comb (the default from N = 3 on;
                    // N ≤ 2 keep the drawn comb, and their datasets their bytes): up to 8 cm
                    // back along the body, behind the teeth for an end dragged among them.
                    grasp_slide: if solid { 0.08 } else { 0.0 },
                    ..Self::default()
                }
            }
        }
    }
}

impl Default for OracleConfig {
    fn default() -> Self {
        Self {
            hover_height: 0.08,
            grasp_height: 0.002,
            carry_height: 0.10,
            place_clearance: 0.004,
            retreat_height: 0.08,
            align_xy_tol: 0.008,
            hover_z_tol: 0.02,
            yaw_tol: 0.05,
            descend_z_tol: 0.004,
            place_xy_tol: 0.008,
            grasp_steps: 4,
            grasp_width_margin: 0.003,
            release_steps: 5,
            phase_timeout: 40,
            pos_gain: 12.0,
            yaw_gain: 2.0,
            tilt_gain: 2.0,
            max_attempts: 3,
            resync: false,
            infer_order: false,
            carry_speed: 1.0,
            recheck_placed: false,
            open_width: 1.0,
            grasp_slide: 0.0,
            crowded_open_width: 0.0,
            action_noise: 0.0,
        }
    }
}
