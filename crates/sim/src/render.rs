//! Pictures of the character: MuJoCo's own renderer, offscreen through EGL (Mesa's software
//! rasteriser on a machine without a GPU), with the reference pose as a translucent ghost
//! beside the simulated character and a camera that follows the root.
//!
//! Nothing here runs unless asked for: EGL is loaded when a [`Renderer`] is made, so training
//! needs no GL libraries.

use std::sync::Arc;

use mujoco_rs::mujoco_c::mjtCatBit;
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::{MjRenderer, RendererError};

use crate::env::Data;
use crate::humanoid::Humanoid;

/// How far the ghost stands from the character, in metres: across the camera's line of sight,
/// so that the two stand side by side in the picture.
pub const GHOST_OFFSET: f64 = 1.0;
/// The ghost's colour: a pale orange, a third opaque.
const GHOST_RGBA: [f32; 4] = [1.0, 0.75, 0.45, 0.35];
/// The command arrow's colour: a saturated green, opaque.
const ARROW_RGBA: [f32; 4] = [0.2, 0.85, 0.3, 1.0];
/// The command arrow's length and radius (metres), and its height over the floor.
const ARROW_LENGTH: f64 = 1.5;
const ARROW_RADIUS: f64 = 0.05;
const ARROW_HEIGHT: f64 = 0.03;
/// The largest picture the model's offscreen buffer holds (`<visual><global offwidth
/// offheight>` in the model).
pub const MAX_SIZE: (u32, u32) = (1920, 1080);

/// Where the camera looks from; it follows the root in every case.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraView {
    /// From behind and to the right, a little above.
    Track,
    /// From the character's right side.
    Side,
    /// From in front.
    Front,
    /// From high above and behind, looking steeply down along world +x (where DeepMimic's
    /// clips travel, so their direction of travel is up the picture): the way to see a turn.
    Above,
}

impl CameraView {
    /// MuJoCo's azimuth of the view, in degrees (0 looks along +x, the way the character faces).
    fn azimuth(self) -> f64 {
        match self {
            CameraView::Above => 0.0,
            CameraView::Track => 45.0,
            CameraView::Side => 90.0,
            CameraView::Front => 180.0,
        }
    }

    /// MuJoCo's elevation of the view, in degrees below the horizon.
    fn elevation(self) -> f64 {
        match self {
            CameraView::Above => -50.0,
            _ => -15.0,
        }
    }

    /// The camera's distance from the root, in metres.
    fn distance(self) -> f64 {
        match self {
            CameraView::Above => 5.0,
            _ => 4.0,
        }
    }
}

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No offscreen OpenGL: the EGL or Mesa libraries are missing or refuse.
    #[error(
        "offscreen rendering is not available ({0}); it needs EGL and Mesa's OpenGL: on Debian or \
         Ubuntu, apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libgles2"
    )]
    NoGl(String),
    /// A size of zero or beyond [`MAX_SIZE`].
    #[error("size {width}x{height}: expected 1x1 to {}x{}", MAX_SIZE.0, MAX_SIZE.1)]
    Size { width: u32, height: u32 },
    /// A `qpos` of the wrong length.
    #[error("a pose of {got} numbers, expected {expected}")]
    Pose { got: usize, expected: usize },
    /// MuJoCo's renderer failed.
    #[error("rendering failed: {0}")]
    Render(String),
}

/// Draws the humanoid, and optionally its reference as a ghost, into RGB pictures.
pub struct Renderer {
    inner: MjRenderer,
    body: Data,
    ghost: Data,
    /// The ghost's horizontal offset from the reference's own position (world x, y).
    ghost_offset: [f64; 2],
    width: u32,
    height: u32,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("width", &self.width)
            .field("height", &self.height)
            .finish_non_exhaustive()
    }
}

impl Renderer {
    /// A renderer of `width`×`height` pictures seen from `view`.
    ///
    /// # Errors
    ///
    /// [`RenderError::Size`] for a size of zero or beyond [`MAX_SIZE`]; [`RenderError::NoGl`]
    /// where there is no offscreen OpenGL.
    pub fn new(
        humanoid: &Arc<Humanoid>,
        width: u32,
        height: u32,
        view: CameraView,
    ) -> Result<Renderer, RenderError> {
        if width == 0 || height == 0 || width > MAX_SIZE.0 || height > MAX_SIZE.1 {
            return Err(RenderError::Size { width, height });
        }
        let mut camera = MjvCamera::new_tracking(humanoid.root_body());
        camera.distance = view.distance();
        camera.elevation = view.elevation();
        camera.azimuth = view.azimuth();
        let inner = MjRenderer::builder()
            .width(width)
            .height(height)
            // The ghost's geoms and the command arrow.
            .num_visual_user_geom(humanoid.model().ngeom() as u32 + 1)
            .camera(camera)
            .build(humanoid.model())
            .map_err(|e| match e {
                RendererError::GlutinError(e) => RenderError::NoGl(e.to_string()),
                other => RenderError::Render(other.to_string()),
            })?;
        Ok(Renderer {
            inner,
            body: humanoid.new_data(),
            ghost: humanoid.new_data(),
            ghost_offset: {
                // Left of the line of sight: the view's direction turned a quarter to the left.
                let azimuth = view.azimuth().to_radians();
                [-azimuth.sin() * GHOST_OFFSET, azimuth.cos() * GHOST_OFFSET]
            },
            width,
            height,
        })
    }

    /// Picture size (width, height).
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Draws the character at `qpos` and, when given, the ghost at `ghost_qpos` moved
    /// [`GHOST_OFFSET`] across the line of sight and an arrow on the floor from the character's
    /// root toward the world yaw `arrow` (radians; a steering command); returns the picture,
    /// RGB, row by row from the top.
    ///
    /// # Errors
    ///
    /// [`RenderError::Pose`] for a `qpos` of the wrong length; [`RenderError::Render`] if
    /// MuJoCo's renderer fails.
    pub fn draw(
        &mut self,
        qpos: &[f64],
        ghost_qpos: Option<&[f64]>,
        arrow: Option<f64>,
    ) -> Result<&[u8], RenderError> {
        let expected = self.body.qpos().len();
        for q in std::iter::once(qpos).chain(ghost_qpos) {
            if q.len() != expected {
                return Err(RenderError::Pose {
                    got: q.len(),
                    expected,
                });
            }
        }
        self.body.qpos_mut().copy_from_slice(qpos);
        // The tracking camera looks at the root's subtree centre of mass.
        self.body.kinematics();
        self.body.com_pos();
        let failed = |e: RendererError| RenderError::Render(e.to_string());
        self.inner.sync_data(&mut self.body).map_err(failed)?;
        let mut camera = self.inner.camera().clone();
        let user = self.inner.user_scene_mut();
        user.clear_geom();
        if let Some(ghost_qpos) = ghost_qpos {
            self.ghost.qpos_mut().copy_from_slice(ghost_qpos);
            self.ghost.qpos_mut()[0] += self.ghost_offset[0];
            self.ghost.qpos_mut()[1] += self.ghost_offset[1];
            self.ghost.kinematics();
            self.ghost.com_pos();
            // The character's bodies only (not the floor), drawn see-through.
            user.update_with_catmask(
                &mut self.ghost,
                &MjvOption::default(),
                &MjvPerturb::default(),
                &mut camera,
                mjtCatBit::mjCAT_DYNAMIC as i32,
            );
            // SAFETY: the scene's `geoms` holds `ngeom` initialised geoms, which the update
            // above just wrote; only their colours change.
            unsafe {
                let scene = user.ffi_mut();
                let geoms = std::slice::from_raw_parts_mut(scene.geoms, scene.ngeom as usize);
                for geom in geoms {
                    geom.rgba = GHOST_RGBA;
                    geom.transparent = 1;
                }
            }
        }
        if let Some(yaw) = arrow {
            let from = [qpos[0], qpos[1], ARROW_HEIGHT];
            let to = [
                from[0] + ARROW_LENGTH * yaw.cos(),
                from[1] + ARROW_LENGTH * yaw.sin(),
                ARROW_HEIGHT,
            ];
            // SAFETY: `create_geom` leaves the material and texture at "none" (-1), and the
            // scene was made with room for one geom beyond the ghost's.
            let geom = unsafe {
                user.create_geom(MjtGeom::mjGEOM_ARROW, None, None, None, Some(ARROW_RGBA))
            };
            geom.connect(ARROW_RADIUS, from, to);
        }
        self.inner.render().map_err(failed)?;
        self.inner
            .rgb_flat()
            .ok_or_else(|| RenderError::Render("no RGB picture".into()))
    }
}
