//! Wires as MuJoCo cables: `composite type="cable"` with the `mujoco.elasticity.cable` plugin.
//!
//! A cable is a chain of `segments` capsule bodies joined by ball joints. The plugin applies, at
//! every joint, the torque of a discrete elastic rod: `(E·I / l)·Δθ` for bending and
//! `(G·J / l)·Δθ` for twist, with `I = πr⁴/4`, `J = πr⁴/2` from the capsule radius `r` and the
//! segment length `l` (MuJoCo's `plugin/elasticity/cable.cc`); its `bend` and `twist` settings are
//! Young's and the shear modulus in Pa. The model is inextensible, and the composite excludes
//! contacts only between neighbouring segments, so wires collide with each other and themselves.
//!
//! Two corrections make the chain match beam theory (checked by the cantilever test in
//! `tests/cable.rs`, derivation in `docs/model.md`):
//! - **mass**: a capsule's end caps add `4/3·πr³` to its volume, so the geom density is chosen
//!   for the wire's linear density, not the material's;
//! - **clamp**: `initial="none"` fixes the first segment rigidly to its parent, so a clamped chain
//!   of `N` segments bends on `N − 1` joints; under its own weight its tip sags `(N−1)²/N²` of an
//!   Euler–Bernoulli beam's `qL⁴/(8EI)`. [`CableSpec::plugin_bend`] scales `E` by that factor.
//!
//! Plugins must be registered before MuJoCo parses a model that names them: [`load_cable_plugin`]
//! does it once per process, with a clear error when the library is missing.

use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use mujoco_rs::wrappers::mj_model::traits::ModelType;

use crate::error::SimError;

/// Name of MuJoCo's cable plugin.
pub const CABLE_PLUGIN: &str = "mujoco.elasticity.cable";
/// The library in MuJoCo's `plugin/` folder that registers [`CABLE_PLUGIN`].
pub const ELASTICITY_LIBRARY: &str = "libelasticity.so";
/// Environment variable that overrides the plugin folder.
pub const PLUGIN_DIR_ENV: &str = "WIRESORT_MUJOCO_PLUGIN_DIR";
/// Standard gravity (m/s²), as in MuJoCo's default `<option gravity>`.
pub const GRAVITY: f64 = 9.81;

/// The folder of MuJoCo's plugin libraries: `$WIRESORT_MUJOCO_PLUGIN_DIR`, else `plugin/` beside
/// the MuJoCo library this build links (`third_party/mujoco/lib/plugin`, set up by
/// `scripts/setup.sh`).
pub fn plugin_dir() -> PathBuf {
    std::env::var_os(PLUGIN_DIR_ENV).map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(option_env!("MUJOCO_DYNAMIC_LINK_DIR").unwrap_or("third_party/mujoco/lib"))
            .join("plugin")
    })
}

/// The elasticity library in plugin folder `dir`, or an error naming the folder.
pub fn plugin_library(dir: &Path) -> Result<PathBuf, SimError> {
    let lib = dir.join(ELASTICITY_LIBRARY);
    if lib.is_file() {
        return Ok(lib);
    }
    Err(SimError::Plugin(format!(
        "{} is missing: MuJoCo's plugin folder {} should hold it (run scripts/setup.sh, or point {PLUGIN_DIR_ENV} at the folder)",
        lib.display(),
        dir.display()
    )))
}

/// Registers the cable plugin with MuJoCo (once per process; later calls return the first
/// outcome). A missing library is an error naming the folder, checked before MuJoCo sees it:
/// MuJoCo itself would end the process on a failed load.
pub fn load_cable_plugin() -> Result<(), SimError> {
    static LOADED: OnceLock<Result<(), String>> = OnceLock::new();
    LOADED
        .get_or_init(|| {
            let lib = plugin_library(&plugin_dir()).map_err(|e| e.to_string())?;
            mujoco_rs::prelude::load_plugin_library(&lib).map_err(|e| format!("{}: {e:?}", lib.display()))?;
            let name = std::ffi::CString::new(CABLE_PLUGIN).expect("no NUL");
            // SAFETY: looks a registered plugin up by a NUL-terminated name; no slot is written.
            let found = unsafe { mujoco_rs::mujoco_c::mjp_getPlugin(name.as_ptr(), std::ptr::null_mut()) };
            if found.is_null() {
                return Err(format!("{} loaded but registered no `{CABLE_PLUGIN}`", lib.display()));
            }
            Ok(())
        })
        .clone()
        .map_err(SimError::Plugin)
}

/// A wire's physical properties.
/// Name prefix of wire `i`'s composite.
pub fn wire_prefix(i: usize) -> String {
    format!("wire{i}_")
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireMaterial {
    /// Outer radius (m): the contact capsule.
    pub radius: f64,
    /// Bending stiffness `E·I` (N·m²).
    pub bending_stiffness: f64,
    /// Torsional stiffness `G·J` (N·m²).
    pub torsional_stiffness: f64,
    /// Mass per length (kg/m).
    pub linear_density: f64,
    /// Sliding friction coefficient of the insulation.
    pub friction: f64,
}

impl WireMaterial {
    /// PVC-insulated stranded copper hook-up wire, 22 AWG (7 × 0.254 mm strands, 1.6 mm outer
    /// diameter), the numbers derived in `docs/model.md`: bending stiffness of seven strands
    /// bending independently, `7·E_Cu·πd⁴/64` with `E_Cu` = 117 GPa (the PVC jacket adds 4 %),
    /// torsion `E·I/(1 + ν)` with ν = 0.3, mass of copper (8,960 kg/m³) and PVC (1,400 kg/m³).
    pub fn hookup_22awg() -> Self {
        let r_out: f64 = 0.8e-3;
        // The jacket fills the section around the strands; its stiffness is left out (4 %).
        Self::stranded_pvc(7.0, r_out, |copper_area| {
            (std::f64::consts::PI * r_out * r_out - copper_area, 0.0)
        })
    }

    /// PVC-insulated stranded copper hook-up wire, UL 1015 18 AWG (16 × 0.254 mm strands,
    /// 0.79 mm PVC wall, 2.75 mm outer diameter), the wire task's default (`docs/model.md`):
    /// sixteen strands bending independently, `16·E_Cu·πd⁴/64` with `E_Cu` = 117 GPa,
    /// plus the plasticised PVC jacket as a tube with E = 20 MPa; torsion `E·I/(1 + ν)` with
    /// ν = 0.3; mass of copper (8,960 kg/m³) and PVC (1,400 kg/m³). The thicker jacket is what
    /// a parallel gripper can pinch off a table: the pads hold it 1.4 mm below its axis.
    pub fn ul1015_18awg() -> Self {
        use std::f64::consts::PI;
        let (r_out, r_core): (f64, f64) = (1.375e-3, 0.585e-3);
        Self::stranded_pvc(16.0, r_out, |_| {
            (PI * (r_out * r_out - r_core * r_core), 20e6 * PI * (r_out.powi(4) - r_core.powi(4)) / 4.0)
        })
    }

    /// `strands` × 0.254 mm copper strands bending independently (E = 117 GPa) in a PVC jacket
    /// of outer radius `r_out`; `jacket(copper area)` gives the jacket's area (m²) and bending
    /// stiffness (N·m²). Torsion `EI/(1 + ν)`, ν = 0.3; copper 8,960 and PVC 1,400 kg/m³;
    /// friction 0.5 (PVC on steel or rubber).
    fn stranded_pvc(strands: f64, r_out: f64, jacket: impl FnOnce(f64) -> (f64, f64)) -> Self {
        use std::f64::consts::PI;
        let d: f64 = 0.254e-3;
        let copper_area = strands * PI * d * d / 4.0;
        let (jacket_area, jacket_ei) = jacket(copper_area);
        let ei = strands * 117e9 * PI * d.powi(4) / 64.0 + jacket_ei;
        Self {
            radius: r_out,
            bending_stiffness: ei,
            torsional_stiffness: ei / 1.3,
            linear_density: copper_area * 8960.0 + jacket_area * 1400.0,
            friction: 0.5,
        }
    }

    /// Second moment of area of the contact capsule's section, `πr⁴/4` (m⁴).
    pub fn section_inertia(&self) -> f64 {
        std::f64::consts::PI * self.radius.powi(4) / 4.0
    }
}

/// How a cable's first end is held.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FirstEnd {
    /// Fixed to the parent body (a clamp; MuJoCo `initial="none"`).
    Clamped,
    /// Free in space (MuJoCo `initial="free"`; a loose piece of wire).
    Free,
}

/// Where a cable starts and which way it runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Start of the first segment in the parent's frame (m).
    pub offset: [f64; 3],
    /// Rotation `[w, x, y, z]` of the direction the cable runs (+x of the rotated frame).
    pub quat: [f64; 4],
    /// How the first end is held.
    pub first: FirstEnd,
}

impl Placement {
    /// A clamped cable at `offset` running along +x rotated by `yaw` (rad) about z.
    pub fn clamped(offset: [f64; 3], yaw: f64) -> Self {
        Self { offset, quat: [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()], first: FirstEnd::Clamped }
    }
}

/// One cable: a material cut to a length and discretised into segments.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CableSpec {
    /// The wire.
    pub material: WireMaterial,
    /// Length (m) from the clamped end to the free end.
    pub length: f64,
    /// Capsule segments (bodies) along it.
    pub segments: usize,
    /// Joint damping per joint (N·m·s/rad); MuJoCo integrates it implicitly.
    pub damping: f64,
    /// Joint armature per joint (kg·m²): rotor-like inertia that keeps the stiff, light segments
    /// stable at the task's 2 ms step.
    pub armature: f64,
}

impl CableSpec {
    /// Joint damping (N·m·s/rad) measured to settle the chain at every segment count from 5 to
    /// 80 (`docs/model.md`; 1e-4 leaves the low modes ringing, none blows up within 0.01 s).
    pub const DAMPING: f64 = 4e-4;
    /// Joint armature (kg·m²) measured to keep a wire pinched between the finger pads stable
    /// (without it the pinched chain diverges within the first control steps).
    pub const ARMATURE: f64 = 1e-7;

    /// The hook-up wire of `length` (m) in `segments` segments, with [`Self::DAMPING`] and
    /// [`Self::ARMATURE`].
    pub fn hookup(length: f64, segments: usize) -> Self {
        Self {
            material: WireMaterial::hookup_22awg(),
            length,
            segments,
            damping: Self::DAMPING,
            armature: Self::ARMATURE,
        }
    }

    /// Segment length `l = length / segments` (m).
    pub fn segment_length(&self) -> f64 {
        self.length / self.segments as f64
    }

    /// The plugin's `bend` (Pa): Young's modulus for the wire's `E·I` on the capsule section,
    /// times the clamp correction `(N−1)²/N²` for a clamped first end (module docs).
    pub fn plugin_bend(&self, first: FirstEnd) -> f64 {
        let n = self.segments as f64;
        let clamp = match first {
            FirstEnd::Clamped => ((n - 1.0) / n).powi(2),
            FirstEnd::Free => 1.0,
        };
        self.material.bending_stiffness / self.material.section_inertia() * clamp
    }

    /// The plugin's `twist` (Pa): the shear modulus for the wire's `G·J` on `J = πr⁴/2`.
    pub fn plugin_twist(&self) -> f64 {
        self.material.torsional_stiffness / (2.0 * self.material.section_inertia())
    }

    /// Geom density (kg/m³) that gives each capsule (cylinder plus end caps) the mass of one
    /// segment of wire.
    pub fn geom_density(&self) -> f64 {
        let (r, l) = (self.material.radius, self.segment_length());
        let volume = std::f64::consts::PI * r * r * l + 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        self.material.linear_density * l / volume
    }

    /// Euler–Bernoulli tip deflection (m) of this cable clamped horizontally and sagging under
    /// its own weight, `qL⁴/(8EI)`, small-deflection regime.
    pub fn cantilever_sag(&self) -> f64 {
        self.material.linear_density * GRAVITY * self.length.powi(4) / (8.0 * self.material.bending_stiffness)
    }

    /// The `<composite>` element: a cable named by `prefix` (bodies `{prefix}B_first`,
    /// `{prefix}B_1`, …, `{prefix}B_last`, geoms `{prefix}G0`…), starting at `offset` in its
    /// parent's frame and extending along +x of the frame `quat` (`[w, x, y, z]`) turns it to;
    /// `first` says whether its first segment is fixed to the parent (the clamp) or free (then
    /// the composite must sit directly in the world body).
    pub fn composite_xml(&self, prefix: &str, place: Placement, rgba: [f32; 4]) -> String {
        let mut x = String::new();
        let Placement { offset, quat, first } = place;
        let initial = match first {
            FirstEnd::Clamped => "none",
            FirstEnd::Free => "free",
        };
        let [ox, oy, oz] = offset;
        let [qw, qx, qy, qz] = quat;
        let [r, g, b, a] = rgba;
        let _ = write!(
            x,
            r#"<composite prefix="{prefix}" type="cable" curve="s" count="{count} 1 1" size="{len}" offset="{ox} {oy} {oz}" quat="{qw} {qx} {qy} {qz}" initial="{initial}">
        <plugin plugin="{CABLE_PLUGIN}">
          <config key="twist" value="{twist:e}"/>
          <config key="bend" value="{bend:e}"/>
          <config key="vmax" value="0"/>
        </plugin>
        <joint kind="main" damping="{damping:e}" armature="{armature:e}"/>
        <geom type="capsule" size="{radius}" density="{density}" friction="{friction} 0.005 0.0001" condim="3" rgba="{r} {g} {b} {a}"/>
      </composite>"#,
            count = self.segments + 1,
            len = self.length,
            twist = self.plugin_twist(),
            bend = self.plugin_bend(first),
            damping = self.damping,
            armature = self.armature,
            radius = self.material.radius,
            density = self.geom_density(),
            friction = self.material.friction,
        );
        x
    }
}

/// Named handles of one cable in a compiled model (bodies `{prefix}B_first`, `{prefix}B_1`, …,
/// `{prefix}B_last` and the tip site `{prefix}S_last`), looked up once.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CableIds {
    bodies: Vec<usize>,
    tip: usize,
    /// qpos address of every ball joint (4 values each), segment 1 onwards (the first segment is
    /// fixed to the clamp).
    joint_qpos: Vec<usize>,
    /// dof address of every ball joint (3 values each).
    joint_dof: Vec<usize>,
}

impl CableIds {
    /// Looks up the cable of `segments` segments named by `prefix`.
    pub fn lookup(model: &MjModel, prefix: &str, segments: usize) -> Result<Self, SimError> {
        let find = |kind: MjtObjBase, label: &'static str, name: String| {
            model.name_to_id(kind, &name).ok_or(SimError::MissingElement { kind: label, name })
        };
        let bodies = (0..segments)
            .map(|i| {
                let name = match i {
                    0 => format!("{prefix}B_first"),
                    i if i + 1 == segments => format!("{prefix}B_last"),
                    i => format!("{prefix}B_{i}"),
                };
                find(MjtObjBase::mjOBJ_BODY, "body", name)
            })
            .collect::<Result<_, _>>()?;
        let tip = find(MjtObjBase::mjOBJ_SITE, "site", format!("{prefix}S_last"))?;
        let (jntadr, qposadr, dofadr) = (model.body_jntadr(), model.jnt_qposadr(), model.jnt_dofadr());
        let mut joint_qpos = Vec::with_capacity(segments);
        let mut joint_dof = Vec::with_capacity(segments);
        for &b in &bodies {
            let j = jntadr[b];
            if j >= 0 {
                joint_qpos.push(qposadr[j as usize] as usize);
                joint_dof.push(dofadr[j as usize] as usize);
            }
        }
        Ok(Self { bodies, tip, joint_qpos, joint_dof })
    }

    /// The cable named by `prefix` with however many segments the model gives it, or `None`
    /// when the model has no such cable.
    pub fn find(model: &MjModel, prefix: &str) -> Option<Result<Self, SimError>> {
        model.name_to_id(MjtObjBase::mjOBJ_BODY, &format!("{prefix}B_first"))?;
        let mut segments = 2;
        while model.name_to_id(MjtObjBase::mjOBJ_BODY, &format!("{prefix}B_{}", segments - 1)).is_some() {
            segments += 1;
        }
        Some(Self::lookup(model, prefix, segments))
    }

    /// Number of segments.
    pub fn segments(&self) -> usize {
        self.bodies.len()
    }

    /// qpos addresses of the ball joints (4 values each), from the clamp outwards.
    pub fn joint_qpos(&self) -> &[usize] {
        &self.joint_qpos
    }

    /// dof addresses of the ball joints (3 values each), from the clamp outwards.
    pub fn joint_dof(&self) -> &[usize] {
        &self.joint_dof
    }

    /// Body ids from the clamped end to the free end.
    pub fn bodies(&self) -> &[usize] {
        &self.bodies
    }

    /// The wire as points from the clamped end to the free end: every segment's start (its body
    /// origin, where its joint sits), then the free tip: `segments + 1` points (m).
    pub fn polyline<M: ModelType>(&self, data: &MjData<M>) -> Vec<[f64; 3]> {
        let mut p: Vec<[f64; 3]> = self.bodies.iter().map(|&b| data.xpos()[b]).collect();
        p.push(data.site_xpos()[self.tip]);
        p
    }
}

/// `scene` (an MJCF document such as [`crate::mjcf::scene_xml`]'s) with the cable plugin declared
/// and `bodies` (cable composites and their fixtures) appended to its world body.
pub fn add_to_scene(scene: &str, bodies: &[String]) -> String {
    let extension = format!("\n  <extension><plugin plugin=\"{CABLE_PLUGIN}\"/></extension>");
    let open = scene.find("<mujoco").and_then(|i| scene[i..].find('>').map(|j| i + j + 1));
    let close = scene.rfind("</worldbody>");
    let (Some(open), Some(close)) = (open, close) else {
        return scene.to_string();
    };
    let mut x = String::with_capacity(scene.len() + 2048);
    x.push_str(&scene[..open]);
    x.push_str(&extension);
    x.push_str(&scene[open..close]);
    for b in bodies {
        x.push_str("  ");
        x.push_str(b);
        x.push_str("\n  ");
    }
    x.push_str(&scene[close..]);
    x
}

/// A scene with the task's solver settings and one cable clamped horizontally at height `z`
/// (for physics checks: cantilever sag, settling, convergence in the segment count).
pub fn cantilever_xml(spec: &CableSpec, z: f64) -> String {
    format!(
        r#"<mujoco model="cantilever">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="Euler" solver="Newton" cone="elliptic" impratio="20" iterations="100" tolerance="1e-8">
    <flag energy="enable"/>
  </option>
  <extension><plugin plugin="{CABLE_PLUGIN}"/></extension>
  <worldbody>
    <body name="clamp" pos="0 0 {z}">
      {}
    </body>
  </worldbody>
</mujoco>"#,
        spec.composite_xml("w0_", Placement::clamped([0.0; 3], 0.0), [0.9, 0.5, 0.1, 1.0])
    )
}
