//! Mixing a whole batch of task and style rewards with one weight.

/// Writes `out[i] = α·task[i] + (1−α)·style[i]` for every step of a batch.
///
/// Computed as `style + α·(task − style)`, which is the same mix, returns equal rewards
/// unchanged, and compiles to one vectorised loop (the slices are cut to one length up front so
/// the loop has no bounds checks).
///
/// # Panics
///
/// If the three slices differ in length.
///
/// ```
/// let mut out = [0.0; 2];
/// balancer::mix(0.25, &[1.0, 2.0], &[0.0, 2.0], &mut out);
/// assert_eq!(out, [0.25, 2.0]);
/// ```
pub fn mix(alpha: f32, task: &[f32], style: &[f32], out: &mut [f32]) {
    assert!(
        task.len() == style.len() && task.len() == out.len(),
        "mix: task ({}), style ({}) and out ({}) must have one length",
        task.len(),
        style.len(),
        out.len()
    );
    for ((o, &t), &s) in out.iter_mut().zip(task).zip(style) {
        *o = s + alpha * (t - s);
    }
}
