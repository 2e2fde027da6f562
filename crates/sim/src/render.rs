//! Offscreen RGB frames of the scene (feature `render`: MuJoCo's renderer on an EGL context,
//! headless; the EGL library is loaded at run time, so a machine without it gets an error, not a
//! failed build).

use mujoco_rs::renderer::MjRenderer;

use crate::error::SimError;
use crate::physics::Physics;

pub use crate::viewpoint::ViewPoint;

/// An offscreen renderer for one scene.
pub struct Renderer {
    inner: MjRenderer,
    width: usize,
    height: usize,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer").field("width", &self.width).field("height", &self.height).finish()
    }
}

impl Renderer {
    /// A `width × height` renderer for `physics`'s model, looking from `view`.
    pub fn new(physics: &Physics, width: usize, height: usize, view: ViewPoint) -> Result<Self, SimError> {
        let mut inner = MjRenderer::new(physics.model(), width, height, 0)
            .map_err(|e| SimError::Render(format!("cannot open an offscreen OpenGL context (EGL): {e}")))?;
        let mut cam = mujoco_rs::wrappers::MjvCamera::new_free(physics.model());
        cam.lookat = view.lookat;
        cam.distance = view.distance;
        cam.azimuth = view.azimuth;
        cam.elevation = view.elevation;
        inner.set_camera(cam);
        Ok(Self { inner, width, height })
    }

    /// Frame size (width, height).
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Writes the last rendered frame as a PNG.
    pub fn save_png(&self, path: &std::path::Path) -> Result<(), SimError> {
        self.inner.save_rgb(path).map_err(|e| SimError::Render(format!("{}: {e}", path.display())))
    }

    /// The current state as RGB rows (height × width × 3 bytes, top row first).
    pub fn frame(&mut self, physics: &mut Physics) -> Result<Vec<u8>, SimError> {
        self.inner.sync_data(physics.data_mut()).map_err(|e| SimError::Render(e.to_string()))?;
        self.inner.render().map_err(|e| SimError::Render(e.to_string()))?;
        self.inner.rgb_flat().map(<[u8]>::to_vec).ok_or_else(|| SimError::Render("no RGB buffer".into()))
    }
}
