//! Placeholder while the crate is set up.
pub use mujoco_rs;
