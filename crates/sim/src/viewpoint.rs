//! Camera viewpoints of the scene (plain data, available without the `render` feature so a task
//! can name the view it is shown from).

/// Where a free camera looks from: MuJoCo's `mjvCamera` look-at point (m), distance (m),
/// azimuth and elevation (degrees).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewPoint {
    pub lookat: [f64; 3],
    pub distance: f64,
    pub azimuth: f64,
    pub elevation: f64,
}

impl ViewPoint {
    /// The whole table from the front, the arm behind it (the stick task).
    pub const TABLE_FRONT: ViewPoint =
        ViewPoint { lookat: [0.0, 0.0, 0.85], distance: 1.35, azimuth: 180.0, elevation: -35.0 };
    /// Closer and steeper, from the front and the side, on the clamp-to-comb strip where the
    /// wires lie (a 2.75 mm wire is a few pixels wide from the front view).
    pub const WIRES: ViewPoint =
        ViewPoint { lookat: [-0.07, 0.0, 0.8], distance: 0.8, azimuth: 90.0, elevation: -50.0 };
}
