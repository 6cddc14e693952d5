//! The balancer over [`ndarray`] views (feature `ndarray`): a trainer that keeps its rewards as
//! `[steps, envs]` (or any other shape) arrays mixes them and takes their batch means in place,
//! contiguous or strided, without copying them into slices first.

use ndarray::{ArrayView, ArrayViewMut, Dimension, Zip};

use crate::{IterationRewards, mix};

/// [`mix`] over arrays of any one shape: `out = α·task + (1−α)·style`, element by element.
///
/// When the three arrays are contiguous with the same memory layout this is the slice loop of
/// [`mix`] over their memory; otherwise (a transposed, sliced or stepped view) it walks them
/// together with [`Zip`], which keeps the innermost loop on the axis that is contiguous where
/// there is one.
///
/// # Panics
///
/// If the three shapes differ.
///
/// ```
/// use ndarray::{array, Array2};
///
/// let task = array![[1.0_f32, 0.0], [2.0, 4.0]];
/// let style = array![[0.0_f32, 1.0], [2.0, 0.0]];
/// let mut out = Array2::zeros((2, 2));
/// // A strided view works too: here the transpose of both inputs.
/// balancer::mix_arrays(0.25, task.t(), style.t(), out.view_mut());
/// assert_eq!(out, array![[0.25, 2.0], [0.75, 1.0]]);
/// ```
pub fn mix_arrays<D: Dimension>(
    alpha: f32,
    task: ArrayView<'_, f32, D>,
    style: ArrayView<'_, f32, D>,
    mut out: ArrayViewMut<'_, f32, D>,
) {
    assert!(
        task.shape() == style.shape() && task.shape() == out.shape(),
        "mix_arrays: task {:?}, style {:?} and out {:?} must have one shape",
        task.shape(),
        style.shape(),
        out.shape()
    );
    let same_layout = task.strides() == style.strides() && task.strides() == out.strides();
    if same_layout
        && let (Some(t), Some(s)) = (task.as_slice_memory_order(), style.as_slice_memory_order())
        && let Some(o) = out.as_slice_memory_order_mut()
    {
        mix(alpha, t, s, o);
        return;
    }
    Zip::from(out)
        .and(task)
        .and(style)
        .for_each(|o, &t, &s| *o = s + alpha * (t - s));
}

impl IterationRewards {
    /// Batch means of per-step task and style rewards held in arrays of any shape (the two
    /// need not match: every element of each is one step). Contiguous arrays are read as one
    /// slice, others element by element; nothing is copied. Empty arrays give zeros, as in
    /// [`IterationRewards::from_batch`].
    ///
    /// ```
    /// use ndarray::array;
    /// use balancer::IterationRewards;
    ///
    /// // [steps, envs]: two steps of three environments.
    /// let task = array![[0.5_f32, 0.7, 0.6], [0.4, 0.8, 0.6]];
    /// let style = array![[-0.2_f32, 0.2, 0.3], [0.1, 0.0, -0.4]];
    /// let rewards = IterationRewards::from_arrays(task.view(), style.view(), 0.5);
    /// assert!((rewards.task_abs - 0.6).abs() < 1e-6);
    /// assert!((rewards.style_abs - 0.2).abs() < 1e-6);
    /// assert!(rewards.style_mean.abs() < 1e-6);
    /// ```
    pub fn from_arrays<D: Dimension, E: Dimension>(
        task: ArrayView<'_, f32, D>,
        style: ArrayView<'_, f32, E>,
        progress: f32,
    ) -> Self {
        fn stats<D: Dimension>(view: &ArrayView<'_, f32, D>) -> crate::RewardStats {
            match view.as_slice_memory_order() {
                Some(slice) => crate::RewardStats::of(slice.iter().copied()),
                None => crate::RewardStats::of(view.iter().copied()),
            }
        }
        Self::from_stats(stats(&task), stats(&style), progress)
    }
}
